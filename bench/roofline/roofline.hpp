// Roofline probes (bench/roofline/roofline.cl): a STREAM triad for the device's memory bandwidth
// and an FMA loop for its arithmetic peak, with scalar references. The benchmark suite places every
// kernel's achieved GB/s and GFLOP/s against these two limits.
#pragma once

#include <cstdint>
#include <memory>
#include <vector>

#include "voxfuse/device.hpp"

namespace voxfuse {

/// Bytes the triad moves per float (two reads and a write) and flops per FMA item-iteration.
constexpr double kTriadBytesPerFloat = 12;
double roofline_fma_flops_per_item_iteration();

/// Device buffers for the two probes; each run blocks until the kernel has finished.
class RooflineProbes {
 public:
  explicit RooflineProbes(std::shared_ptr<Device> device);
  /// Uploads the triad's inputs (equal sizes, a multiple of 16 floats); allocates a.
  void set_triad_inputs(const std::vector<float>& b, const std::vector<float>& c);
  /// a = b + s c on the device; returns the wall seconds of the launch and its completion.
  double run_triad(float s);
  std::vector<float> triad_result();
  /// `items` work items of the FMA loop; returns wall seconds.
  double run_fma(size_t items, int iterations, float mul, float add);
  std::vector<float> fma_result();

 private:
  std::shared_ptr<Device> device_;
  cl::Kernel triad_, fma_;
  cl::Buffer a_, b_, c_, out_;
  size_t n_ = 0, items_ = 0;
};

/// Scalar references: a[i] = b[i] + s c[i], and the per-item sums of the FMA chains.
std::vector<float> roofline_triad_reference(const std::vector<float>& b,
                                            const std::vector<float>& c, float s);
std::vector<float> roofline_fma_reference(size_t items, int iterations, float mul, float add);

}  // namespace voxfuse
