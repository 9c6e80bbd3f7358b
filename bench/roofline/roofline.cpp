// Roofline probes on the device (roofline.cl, embedded with bench/roofline/CMakeLists.txt) and
// their scalar references.
#include "roofline.hpp"

#include <chrono>
#include <cmath>
#include <sstream>
#include <string>

#include "roofline_shared.h"
#include "voxfuse/errors.hpp"
#include "voxfuse/program_cache.hpp"

namespace voxfuse {
namespace roofline_detail {
extern const char* const kKernel;        // roofline.cl
extern const char* const kSharedHeader;  // roofline_shared.h
}  // namespace roofline_detail

namespace {

double wall_s() {
  return std::chrono::duration<double>(std::chrono::steady_clock::now().time_since_epoch()).count();
}

// roofline.cl as one source: roofline_shared.h from this folder (embedded beside it), the
// library's kernels/common/ headers from its embedded kernels.
std::string expanded(const char* text, const char* name) {
  std::istringstream in(text);
  std::string out = std::string("#line 1 \"") + name + "\"\n", line;
  const std::string include = "#include \"";
  for (int number = 1; std::getline(in, line); ++number) {
    if (line.rfind(include, 0) != 0) {
      out += line + "\n";
      continue;
    }
    const std::string file =
        line.substr(include.size(), line.find('"', include.size()) - include.size());
    out += file == "roofline_shared.h"
               ? expanded(roofline_detail::kSharedHeader, "roofline_shared.h")
               : kernel_source(file);
    out += "#line " + std::to_string(number + 1) + " \"" + name + "\"\n";
  }
  return out;
}

}  // namespace

double roofline_fma_flops_per_item_iteration() {
  return 2.0 * VF_ROOFLINE_VALUES;
}

RooflineProbes::RooflineProbes(std::shared_ptr<Device> device) : device_(std::move(device)) {
  cl::Program program = device_->programs().get_source(
      "roofline.cl", expanded(roofline_detail::kKernel, "roofline.cl"));
  cl_guard("creating the roofline kernels", [&] {
    triad_ = cl::Kernel(program, "roofline_triad");
    fma_ = cl::Kernel(program, "roofline_fma");
  });
}

void RooflineProbes::set_triad_inputs(const std::vector<float>& b, const std::vector<float>& c) {
  if (b.size() != c.size() || b.empty() || b.size() % 16)
    throw Error("roofline: triad inputs of " + std::to_string(b.size()) + " and " +
                std::to_string(c.size()) + " floats (equal, a non-zero multiple of 16)");
  n_ = b.size();
  const size_t bytes = n_ * sizeof(float);
  b_ = device_->buffer(CL_MEM_READ_ONLY | CL_MEM_COPY_HOST_PTR, bytes, "roofline triad b",
                       const_cast<float*>(b.data()));
  c_ = device_->buffer(CL_MEM_READ_ONLY | CL_MEM_COPY_HOST_PTR, bytes, "roofline triad c",
                       const_cast<float*>(c.data()));
  a_ = device_->buffer(CL_MEM_WRITE_ONLY, bytes, "roofline triad a");
}

double RooflineProbes::run_triad(float s) {
  if (!n_) throw Error("roofline: run_triad before set_triad_inputs");
  return cl_guard("roofline triad (kernel roofline_triad)", [&] {
    triad_.setArg(0, b_);
    triad_.setArg(1, c_);
    triad_.setArg(2, a_);
    triad_.setArg(3, s);
    const double t0 = wall_s();
    device_->launch(triad_, cl::NDRange(n_ / 16), cl::NullRange, "kernel roofline_triad");
    device_->queue().finish();
    return wall_s() - t0;
  });
}

std::vector<float> RooflineProbes::triad_result() {
  std::vector<float> a(n_);
  cl_guard("reading the roofline triad", [&] {
    device_->queue().enqueueReadBuffer(a_, CL_TRUE, 0, n_ * sizeof(float), a.data());
  });
  return a;
}

double RooflineProbes::run_fma(size_t items, int iterations, float mul, float add) {
  if (items == 0 || iterations < 0)
    throw Error("roofline: FMA loop of " + std::to_string(items) + " items and " +
                std::to_string(iterations) + " iterations");
  return cl_guard("roofline FMA loop (kernel roofline_fma)", [&] {
    if (items != items_) {
      out_ = device_->buffer(CL_MEM_WRITE_ONLY, items * sizeof(float), "roofline FMA sums");
      items_ = items;
    }
    fma_.setArg(0, out_);
    fma_.setArg(1, iterations);
    fma_.setArg(2, mul);
    fma_.setArg(3, add);
    const double t0 = wall_s();
    device_->launch(fma_, cl::NDRange(items), cl::NullRange, "kernel roofline_fma");
    device_->queue().finish();
    return wall_s() - t0;
  });
}

std::vector<float> RooflineProbes::fma_result() {
  std::vector<float> out(items_);
  cl_guard("reading the roofline FMA sums", [&] {
    device_->queue().enqueueReadBuffer(out_, CL_TRUE, 0, items_ * sizeof(float), out.data());
  });
  return out;
}

std::vector<float> roofline_triad_reference(const std::vector<float>& b,
                                            const std::vector<float>& c, float s) {
  std::vector<float> a(b.size());
  for (size_t i = 0; i < b.size(); ++i) a[i] = b[i] + s * c[i];
  return a;
}

std::vector<float> roofline_fma_reference(size_t items, int iterations, float mul, float add) {
  std::vector<float> out(items);
  for (size_t i = 0; i < items; ++i) {
    float x[VF_ROOFLINE_CHAINS][VF_ROOFLINE_LANES];
    for (int c = 0; c < VF_ROOFLINE_CHAINS; ++c)
      for (int l = 0; l < VF_ROOFLINE_LANES; ++l)
        x[c][l] = vf_roofline_start(static_cast<vf_uint>(i), c, l);
    for (int it = 0; it < iterations; ++it)
      for (auto& chain : x)
        for (float& v : chain) v = std::fma(v, mul, add);
    // The kernel's summation order: chains pairwise, then lanes pairwise.
    float s[VF_ROOFLINE_LANES];
    for (int l = 0; l < VF_ROOFLINE_LANES; ++l)
      s[l] =
          ((x[0][l] + x[1][l]) + (x[2][l] + x[3][l])) + ((x[4][l] + x[5][l]) + (x[6][l] + x[7][l]));
    out[i] = ((s[0] + s[1]) + (s[2] + s[3])) + ((s[4] + s[5]) + (s[6] + s[7])) +
             (((s[8] + s[9]) + (s[10] + s[11])) + ((s[12] + s[13]) + (s[14] + s[15])));
  }
  return out;
}

}  // namespace voxfuse
