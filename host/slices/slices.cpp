// Slice pictures on the device (kernels/slices.cl) and their scalar reference.
#include "voxfuse/slices.hpp"

#include <algorithm>
#include <cmath>

#include "common/slices_shared.h"
#include "common/trilinear.h"
#include "voxfuse/errors.hpp"

namespace voxfuse {

static_assert(sizeof(SliceParams) == 432, "SliceParams must match the OpenCL layout");

const char* axis_name(Axis a) {
  switch (a) {
    case Axis::Sagittal:
      return "sagittal";
    case Axis::Coronal:
      return "coronal";
    default:
      return "axial";
  }
}

namespace {

// Fills the shared parameter struct; checks the style against the property count.
SliceParams make_params(const Grid& g, int props, const SliceStyle& style, const SliceView& view) {
  if (props < 1 || props > VF_SLICES_MAX_PROPS)
    throw Error("slices: " + std::to_string(props) + " properties (1 to 16 supported)");
  if (style.colours.size() != static_cast<size_t>(props) ||
      style.windows.size() != static_cast<size_t>(props))
    throw Error("slices: style has " + std::to_string(style.colours.size()) + " colours and " +
                std::to_string(style.windows.size()) + " windows for " + std::to_string(props) +
                " properties");
  SliceParams p{};
  for (int a = 0; a < 3; ++a) p.dims[a] = static_cast<vf_int>(g.dims[a]);
  p.props = props;
  p.axis = static_cast<vf_int>(view.axis);
  const int ua = p.axis == 0 ? 1 : 0, va = p.axis == 2 ? 1 : 2;
  const double px =
      view.pixel_mm > 0 ? view.pixel_mm : std::min({g.spacing[0], g.spacing[1], g.spacing[2]});
  p.step_u = static_cast<float>(px / g.spacing[ua]);
  p.step_v = static_cast<float>(px / g.spacing[va]);
  p.width = std::max(1, static_cast<int>(std::lround(g.dims[ua] / p.step_u)));
  p.height = std::max(1, static_cast<int>(std::lround(g.dims[va] / p.step_v)));
  p.slice = view.slice;
  for (int k = 0; k < props; ++k) {
    for (int c = 0; c < 3; ++c) p.colour[k][c] = style.colours[k][c];
    p.window[k][0] = style.windows[k][0];
    p.window[k][1] = style.windows[k][1];
    if (!(p.window[k][1] != p.window[k][0]))
      throw Error("slices: window of property " + std::to_string(k) + " is empty");
  }
  return p;
}

}  // namespace

SliceView mid_slice(const Grid& grid, Axis axis, double pixel_mm) {
  SliceView v;
  v.axis = axis;
  v.slice = static_cast<float>((grid.dims[static_cast<int>(axis)] - 1) / 2);
  v.pixel_mm = pixel_mm;
  return v;
}

SliceRenderer::SliceRenderer(std::shared_ptr<Device> device, const Grid& grid,
                             const std::vector<float>& planar, int properties)
    : device_(std::move(device)), grid_(grid), properties_(properties) {
  if (planar.size() != static_cast<size_t>(grid.voxels()) * properties)
    throw Error("slices: " + std::to_string(planar.size()) + " values for " +
                std::to_string(properties) + " volumes of " + std::to_string(grid.voxels()));
  // Non-finite voxels (NaN, +-inf) show as 0: no NaN pixels.
  std::vector<float> scratch;
  const std::vector<float>& values = zero_non_finite(planar, scratch, "slices");
  props_ = device_->buffer(CL_MEM_READ_ONLY | CL_MEM_COPY_HOST_PTR, values.size() * 4,
                           "slice property volumes", const_cast<float*>(values.data()));
  kernel_ = device_->kernel("slices.cl", "slices_colour");
}

Image SliceRenderer::render(const SliceStyle& style, const SliceView& view) {
  const SliceParams p = make_params(grid_, properties_, style, view);
  Image img;
  img.width = p.width;
  img.height = p.height;
  img.rgba.resize(static_cast<size_t>(p.width) * p.height * 4);
  cl_guard("rendering a slice (kernel slices_colour)", [&] {
    auto& q = device_->queue();
    cl::Buffer params = device_->buffer(CL_MEM_READ_ONLY | CL_MEM_COPY_HOST_PTR, sizeof p,
                                        "slice parameters", const_cast<SliceParams*>(&p));
    cl::Buffer out = device_->buffer(CL_MEM_WRITE_ONLY, img.rgba.size() * 4, "slice image");
    kernel_.setArg(0, props_);
    kernel_.setArg(1, params);
    kernel_.setArg(2, out);
    device_->launch(kernel_, cl::NDRange(p.width, p.height), cl::NullRange, "kernel slices_colour");
    q.enqueueReadBuffer(out, CL_TRUE, 0, img.rgba.size() * 4, img.rgba.data());
  });
  return img;
}

Image render_slice_reference(const Grid& grid, const std::vector<float>& planar, int properties,
                             const SliceStyle& style, const SliceView& view) {
  const SliceParams p = make_params(grid, properties, style, view);
  Image img;
  img.width = p.width;
  img.height = p.height;
  img.rgba.assign(static_cast<size_t>(p.width) * p.height * 4, 0.0f);
  const size_t n = static_cast<size_t>(grid.voxels());
  for (int py = 0; py < p.height; ++py)
    for (int px = 0; px < p.width; ++px) {
      float xyz[3];
      vf_slice_voxel(&p, px, py, xyz);
      float c[3] = {0, 0, 0};
      for (int k = 0; k < properties; ++k) {
        if (p.colour[k][0] == 0 && p.colour[k][1] == 0 && p.colour[k][2] == 0) continue;
        const float v = vf_trilinear(planar.data() + k * n, p.dims[0], p.dims[1], p.dims[2], xyz[0],
                                     xyz[1], xyz[2]);
        const float w = vf_slice_weight(&p, k, v);
        for (int ch = 0; ch < 3; ++ch) c[ch] += w * p.colour[k][ch];
      }
      float* o = &img.rgba[(static_cast<size_t>(py) * p.width + px) * 4];
      for (int ch = 0; ch < 3; ++ch) o[ch] = vf_clamp01(c[ch]);
      o[3] = 1.0f;
    }
  return img;
}

}  // namespace voxfuse
