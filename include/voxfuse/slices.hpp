// Axis-aligned slice pictures of property volumes coloured by the first paper's Eq. 2
// (C = sum_k C_k p_k), on the device, with a scalar reference; and montages of them.
#pragma once

#include <array>
#include <memory>
#include <string>
#include <vector>

#include "voxfuse/device.hpp"
#include "voxfuse/io.hpp"
#include "voxfuse/volume.hpp"

namespace voxfuse {

enum class Axis { Sagittal = 0, Coronal = 1, Axial = 2 };
const char* axis_name(Axis a);

/// How each property becomes colour: weight = clamp((v - lo) / (hi - lo)), C += weight * C_k.
struct SliceStyle {
  std::vector<std::array<float, 3>> colours;
  std::vector<std::array<float, 2>> windows;  ///< {lo, hi} per property
};

/// What to cut: the axis, the voxel coordinate along it, and the pixel size in mm (the
/// in-plane spacing is resampled to square pixels, so anisotropic grids look right).
struct SliceView {
  Axis axis = Axis::Axial;
  float slice = 0;
  double pixel_mm = 0;  ///< 0: the smallest spacing of the grid
};

/// Uploads K planar property volumes once and renders slices of them.
class SliceRenderer {
 public:
  SliceRenderer(std::shared_ptr<Device> device, const Grid& grid, const std::vector<float>& planar,
                int properties);
  Image render(const SliceStyle& style, const SliceView& view);

 private:
  std::shared_ptr<Device> device_;
  Grid grid_;
  int properties_;
  cl::Buffer props_;
  cl::Kernel kernel_;
};

/// The scalar C++ reference of the slices_colour kernel (double accumulation not needed:
/// the same float formula, evaluated on the host).
Image render_slice_reference(const Grid& grid, const std::vector<float>& planar, int properties,
                             const SliceStyle& style, const SliceView& view);

/// The middle slice of grid along axis.
SliceView mid_slice(const Grid& grid, Axis axis, double pixel_mm = 0);

/// Places tiles left to right in rows of `columns`, with a gap of background colour.
Image tile_images(const std::vector<Image>& tiles, int columns, int gap = 4);

/// Appends a legend row: a colour swatch and a label per entry (text when a font is found).
Image add_legend(const Image& image, const std::vector<std::string>& labels,
                 const std::vector<std::array<float, 3>>& colours);

}  // namespace voxfuse
