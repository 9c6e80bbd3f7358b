// Resampling a volume onto a reference grid on the device (kernels/resample.cl): each
// reference voxel goes reference-voxel -> world -> source-voxel and is sampled there,
// trilinearly or with a Lanczos-3 windowed sinc; voxels outside the source are 0 and marked
// invalid. The scalar reference runs the same per-voxel code (common/resample_shared.h).
#pragma once

#include <array>
#include <cstdint>
#include <string>
#include <vector>

#include "voxfuse/device.hpp"
#include "voxfuse/volume.hpp"

namespace voxfuse {

enum class Interpolation { Trilinear, Sinc };

/// "trilinear" or "sinc" (Lanczos-3); throws Error.
Interpolation parse_interpolation(const std::string& name);

/// A source volume on a reference grid: float values (0 outside the source) and a validity
/// byte per voxel (1 where the reference voxel's centre lies within the source's voxel box).
struct Resampled {
  Volume values;               ///< F32 on the reference grid (its affine and codes)
  std::vector<uint8_t> valid;  ///< one per reference voxel
  double kernel_ms = 0;        ///< the device kernel's own time (0 for the reference)
};

/// The 3x4 matrix (row-major) taking reference voxel indices to source voxel indices:
/// inverse(source affine) * reference affine.
std::array<double, 12> reference_to_source(const Grid& reference, const Grid& source);

/// Resamples `source` at the voxels of `reference` on the device. Non-finite source values
/// count as 0. Throws Error naming the source on a singular affine or too large a grid.
Resampled resample(Device& device, const Volume& source, const Grid& reference,
                   Interpolation method = Interpolation::Trilinear);
/// The scalar C++ reference of resample (the same per-voxel code, on the host).
Resampled resample_reference(const Volume& source, const Grid& reference,
                             Interpolation method = Interpolation::Trilinear);

}  // namespace voxfuse
