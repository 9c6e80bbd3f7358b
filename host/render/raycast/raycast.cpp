// The device ray caster: uploads the property volumes once, keeps the precomputed density
// gradient (per set of material opacities) and channel gradients, and renders frames with
// the kernel variant the settings select (kernels/raycast.cl, kernels/raycast_prep.cl), or
// on CPU devices ray packets where the pipeline allows (kernels/raycast_packet.cl).
#include <algorithm>
#include <cmath>
#include <map>

#include "render/raycast/raycast_setup.hpp"
#include "voxfuse/device.hpp"
#include "voxfuse/errors.hpp"
#include "voxfuse/memory.hpp"
#include "voxfuse/program_cache.hpp"
#include "voxfuse/render.hpp"

namespace voxfuse {

using render_detail::Setup;

struct VolumeRenderer::Impl {
  std::shared_ptr<Device> device;
  Grid grid;
  int properties = 0;
  size_t nvox = 0;
  cl::Buffer props;
  // Voxels that were NaN or +-inf: NaN in props (channels: empty samples); the material
  // modes read props_zero, a copy with them 0, made on first use.
  int64_t non_finite = 0;
  cl::Buffer props_zero;
  render_detail::BrickRanges ranges;  // per-brick value ranges, for empty-space skipping
  // The gradient volumes of the last configuration, keyed by what they depend on.
  std::string grad_key;
  cl::Buffer grads;
  // P&GF's decision input: the channels' |G| interleaved (float4), made from grads on first use.
  std::string mags_key;
  cl::Buffer mags;
  float gmin = 0, gmax = 0;
  // Sampling::Images: read-only 3D image copies of the property volumes (CL_R) and of the
  // gradient volumes (CL_RGBA, for grads_key), made on first use; dummy fills unused slots.
  std::vector<cl::Image3D> prop_images, grad_images;
  std::string grad_images_key;
  bool prop_images_zero = false;  // prop_images hold props_zero
  cl::Image3D dummy;
  int formats_ok = -1;  // CL_R and CL_RGBA float 3D images supported (-1: not asked yet)
  // Channels on their own grids: their layout in props (grid is the reference grid).
  bool own = false;
  render_detail::OwnGrids og;

  // Checks memory for `values` (and their gradients), uploads them with non-finite values
  // as NaN; the brick ranges are the caller's.
  std::vector<float> upload(const std::vector<float>& values);

  // The property volumes a mode reads: props, or for the material modes props_zero.
  const cl::Buffer& values(bool materials);
  // Computes (or reuses) the gradient volumes the setup samples.
  void prepare_gradients(Setup& s, const cl::Buffer& values);
  // Whether this frame samples images (throws for Sampling::Images when it cannot).
  bool use_images(const Setup& s, Sampling mode);
  // Creates (or reuses) the images of the property and gradient volumes.
  void prepare_images(const Setup& s, bool materials);
};

std::vector<float> VolumeRenderer::Impl::upload(const std::vector<float>& planar) {
  // The volumes plus the largest gradient set (4 floats per voxel and volume), checked
  // against the host (a copy with non-finite values as NaN) and the device before the first
  // allocation.
  require_memory("render", uint64_t(planar.size()) * 4, uint64_t(planar.size()) * 20 + nvox * 4,
                 device.get());
  // (P&GF's magnitudes add one more float4 volume to several channels' gradients.)
  device->require_memory(
      "render", {{"render property volumes", uint64_t(planar.size()) * 4},
                 {"render gradient volumes", uint64_t(planar.size()) * 16},
                 {"render gradient magnitudes", properties >= 2 ? uint64_t(nvox) * 16 : 0}});
  // Non-finite voxels (NaN, +-inf) are empty space: uploaded as NaN, which the kernels test
  // (vf_sample_void; gradients reading one are 0), so no sample, gradient or pixel is NaN.
  std::vector<float> nan = render_detail::device_values(planar, false);
  const std::vector<float>& values = nan.empty() ? planar : nan;
  non_finite = std::count_if(nan.begin(), nan.end(), [](float v) { return std::isnan(v); });
  if (non_finite > 0)
    warn("render: " + std::to_string(non_finite) +
         " voxel values are NaN or inf: they are empty space");
  props = device->buffer(CL_MEM_READ_ONLY | CL_MEM_COPY_HOST_PTR, values.size() * 4,
                         "render property volumes", const_cast<float*>(values.data()));
  return nan;
}

VolumeRenderer::VolumeRenderer(std::shared_ptr<Device> device, const Grid& grid,
                               const std::vector<float>& planar, int properties)
    : impl_(std::make_unique<Impl>()) {
  Impl& m = *impl_;
  m.device = std::move(device);
  m.grid = grid;
  m.properties = properties;
  m.nvox = static_cast<size_t>(grid.voxels());
  if (properties < 1 || planar.size() != m.nvox * properties)
    throw Error("render: " + std::to_string(planar.size()) + " values for " +
                std::to_string(properties) + " volumes of " + std::to_string(m.nvox) + " voxels");
  const std::vector<float> nan = m.upload(planar);
  m.ranges = render_detail::brick_ranges(grid, (nan.empty() ? planar : nan).data(), properties,
                                         render_detail::kBrick);
}

VolumeRenderer::VolumeRenderer(std::shared_ptr<Device> device, const Grid& reference,
                               const std::vector<Volume>& volumes)
    : impl_(std::make_unique<Impl>()) {
  Impl& m = *impl_;
  if (volumes.empty()) throw Error("render: no volumes");
  m.device = std::move(device);
  m.grid = reference;
  m.properties = int(volumes.size());
  m.nvox = static_cast<size_t>(reference.voxels());
  std::vector<Grid> grids;
  for (const Volume& v : volumes) {
    grids.push_back(v.grid);
    m.own = m.own || !(grid_difference(reference, v.grid) <= 1e-3);
  }
  std::vector<float> planar;
  for (const Volume& v : volumes) {
    const std::vector<float> f = v.to_float();
    planar.insert(planar.end(), f.begin(), f.end());
  }
  if (!m.own) {
    const std::vector<float> nan = m.upload(planar);
    m.ranges = render_detail::brick_ranges(reference, (nan.empty() ? planar : nan).data(),
                                           m.properties, render_detail::kBrick);
    return;
  }
  m.og = render_detail::own_grids(reference, grids);
  const std::vector<float> nan = m.upload(planar);
  m.ranges = render_detail::own_brick_ranges(reference, m.og, (nan.empty() ? planar : nan).data(),
                                             render_detail::kBrick);
}

bool VolumeRenderer::own_grids() const {
  return impl_->own;
}

const cl::Buffer& VolumeRenderer::Impl::values(bool materials) {
  if (!materials || non_finite == 0) return props;
  if (props_zero() == nullptr) {
    const size_t n = nvox * size_t(properties);
    props_zero = device->buffer(CL_MEM_READ_WRITE, n * 4, "render probability volumes");
    cl_guard("zeroing non-finite probabilities (kernels/raycast_prep.cl)", [&] {
      cl::Kernel k = device->kernel("raycast_prep.cl", "raycast_nan_to_zero");
      k.setArg(0, props);
      k.setArg(1, props_zero);
      k.setArg(2, cl_long(n));
      device->launch(k, cl::NDRange(n), cl::NullRange, "kernel raycast_nan_to_zero");
    });
  }
  return props_zero;
}

VolumeRenderer::~VolumeRenderer() = default;

bool VolumeRenderer::Impl::use_images(const Setup& s, Sampling mode) {
  if (mode == Sampling::Buffers) return false;
  if (own) {
    if (mode == Sampling::Images)
      throw Error("render: sampling images: volumes on their own grids sample buffers");
    return false;
  }
  const DeviceInfo& d = device->info();
  if (mode == Sampling::Auto && d.type != "gpu" && d.type != "accelerator") return false;
  std::string why;
  if (s.params.fusion == VF_FUSION_ISO) {
    why = "the iso mode samples buffers";
  } else if (s.otf) {
    why = "gradients on the fly sample buffers";
  } else if (!d.image_support) {
    why = "device " + d.name + " has no image support";
  } else if (size_t(grid.dims[0]) > d.image3d_max[0] || size_t(grid.dims[1]) > d.image3d_max[1] ||
             size_t(grid.dims[2]) > d.image3d_max[2]) {
    why = "volume " + std::to_string(grid.dims[0]) + "x" + std::to_string(grid.dims[1]) + "x" +
          std::to_string(grid.dims[2]) + " exceeds the device's 3D image limit " +
          std::to_string(d.image3d_max[0]) + "x" + std::to_string(d.image3d_max[1]) + "x" +
          std::to_string(d.image3d_max[2]);
  } else {
    if (formats_ok < 0) {
      std::vector<cl::ImageFormat> formats;
      cl_guard("listing 3D image formats", [&] {
        device->context().getSupportedImageFormats(CL_MEM_READ_ONLY, CL_MEM_OBJECT_IMAGE3D,
                                                   &formats);
      });
      bool r = false, rgba = false;
      for (const auto& f : formats) {
        if (f.image_channel_data_type != CL_FLOAT) continue;
        r = r || f.image_channel_order == CL_R;
        rgba = rgba || f.image_channel_order == CL_RGBA;
      }
      formats_ok = r && rgba;
    }
    if (!formats_ok) why = "device " + d.name + " lacks CL_R or CL_RGBA float 3D images";
  }
  if (why.empty()) return true;
  if (mode == Sampling::Images) throw Error("render: sampling images: " + why);
  return false;
}

void VolumeRenderer::Impl::prepare_images(const Setup& s, bool materials) {
  auto& q = device->queue();
  const size_t w = grid.dims[0], h = grid.dims[1], dd = grid.dims[2];
  const std::array<size_t, 3> origin = {0, 0, 0}, region = {w, h, dd};
  cl_guard("creating 3D images of the render volumes", [&] {
    if (dummy() == nullptr)
      dummy = cl::Image3D(device->context(), CL_MEM_READ_ONLY, cl::ImageFormat(CL_RGBA, CL_FLOAT),
                          1, 1, 1);
    const bool zero = materials && non_finite > 0;
    if (prop_images.empty() || prop_images_zero != zero) {
      prop_images.clear();
      for (int k = 0; k < properties; ++k) {
        prop_images.emplace_back(device->context(), CL_MEM_READ_ONLY,
                                 cl::ImageFormat(CL_R, CL_FLOAT), w, h, dd);
        q.enqueueCopyBufferToImage(values(materials), prop_images.back(), k * nvox * 4, origin,
                                   region);
      }
      prop_images_zero = zero;
    }
    if (s.grads > 0 && grad_images_key != grad_key) {
      grad_images.clear();
      for (int k = 0; k < s.grads; ++k) {
        grad_images.emplace_back(device->context(), CL_MEM_READ_ONLY,
                                 cl::ImageFormat(CL_RGBA, CL_FLOAT), w, h, dd);
        q.enqueueCopyBufferToImage(grads, grad_images.back(), k * nvox * 16, origin, region);
      }
      grad_images_key = grad_key;
    }
  });
}

void VolumeRenderer::Impl::prepare_gradients(Setup& s, const cl::Buffer& props) {
  if (s.grads == 0) return;
  // On the fly, no volume is read; only Eq. 9's |G| range still comes from the volume.
  if (s.otf && !(s.density && s.params.fusion == VF_FUSION_GRADIENT)) return;
  if (own) {  // each channel's gradient on its own grid, at its own offset
    const std::string key = "own method " + std::to_string(s.params.grad_method);
    if (key == grad_key) return;
    grads = device->buffer(CL_MEM_READ_WRITE, size_t(og.values) * 16, "render gradient volumes");
    cl_guard("precomputing gradients (kernels/raycast_prep.cl)", [&] {
      cl::Kernel sobel = device->kernel("raycast_prep.cl", "raycast_sobel");
      for (int k = 0; k < s.grads; ++k) {
        const RaycastParams own_params = render_detail::own_volume_params(s.params, og, k);
        cl::Buffer params =
            device->buffer(CL_MEM_READ_ONLY | CL_MEM_COPY_HOST_PTR, sizeof own_params,
                           "render parameters", const_cast<RaycastParams*>(&own_params));
        const Grid& g = og.grids[k];
        sobel.setArg(0, props);
        sobel.setArg(1, cl_long(og.at[k]));
        sobel.setArg(2, params);
        sobel.setArg(3, grads);
        sobel.setArg(4, cl_long(og.at[k]));
        device->launch(sobel, cl::NDRange(g.dims[0], g.dims[1], g.dims[2]), cl::NullRange,
                       "kernel raycast_sobel");
      }
      device->queue().finish();
    });
    grad_key = key;
    return;
  }
  // Density gradients depend on the visible materials' opacities; channel gradients on
  // nothing; both on the method and the field (per component or of the norm).
  const int field = s.params.grad_field;
  std::string key = field == VF_GFIELD_DENSITY ? "density"
                    : field == VF_GFIELD_NORM  ? "norm"
                                               : "channels";
  key += " method " + std::to_string(s.params.grad_method);
  for (int k = 0; s.density && k < s.slots; ++k)
    key += " " + std::to_string(s.params.active[k]) + ":" + std::to_string(s.params.material[k][3]);
  if (key != grad_key) {
    auto& q = device->queue();
    cl::Buffer params = device->buffer(CL_MEM_READ_ONLY | CL_MEM_COPY_HOST_PTR, sizeof s.params,
                                       "render parameters", &s.params);
    grads = device->buffer(CL_MEM_READ_WRITE, nvox * 16 * s.grads, "render gradient volumes");
    cl_guard("precomputing gradients (kernels/raycast_prep.cl)", [&] {
      const cl::NDRange all(grid.dims[0], grid.dims[1], grid.dims[2]);
      cl::Kernel sobel = device->kernel("raycast_prep.cl", "raycast_sobel");
      if (field != VF_GFIELD_CHANNELS) {
        // One scalar field first (the density or the norm), then its gradient.
        cl::Buffer d = device->buffer(CL_MEM_READ_WRITE, nvox * 4, "render density volume");
        cl::Kernel dk =
            device->kernel("raycast_prep.cl", s.density ? "raycast_density" : "raycast_norm");
        dk.setArg(0, props);
        dk.setArg(1, params);
        dk.setArg(2, d);
        device->launch(dk, cl::NDRange(nvox), cl::NullRange, "kernel raycast_density");
        sobel.setArg(0, d);
        sobel.setArg(1, cl_long(0));
        sobel.setArg(2, params);
        sobel.setArg(3, grads);
        sobel.setArg(4, cl_long(0));
        device->launch(sobel, all, cl::NullRange, "kernel raycast_sobel");
      } else {
        // One Sobel pass per channel, each into its own float4 volume of grads.
        for (int k = 0; k < s.grads; ++k) {
          sobel.setArg(0, props);
          sobel.setArg(1, cl_long(k * nvox));
          sobel.setArg(2, params);
          sobel.setArg(3, grads);
          sobel.setArg(4, cl_long(k * nvox));
          device->launch(sobel, all, cl::NullRange, "kernel raycast_sobel");
        }
      }
      // Eq. 9's global |G| range, over the density's gradient (channels: unused).
      if (s.density) {
        std::vector<float> g(nvox * 4);
        q.enqueueReadBuffer(grads, CL_TRUE, 0, g.size() * 4, g.data());
        render_detail::set_gradient_range(s.params, g);
        gmin = s.params.gmin;
        gmax = s.params.gmax;
      }
      q.finish();
    });
    grad_key = key;
  }
  s.params.gmin = gmin;
  s.params.gmax = gmax;
  // P&GF decide on every channel's |G|: with 2-4 channels they are also interleaved in one
  // float4 volume, which the packet kernel reads once for all.
  const bool pgf = s.params.fusion == VF_FUSION_PGF_OPP || s.params.fusion == VF_FUSION_PGF_MPP;
  s.mags = pgf && field == VF_GFIELD_CHANNELS && s.grads >= 2 && s.grads <= 4;
  if (s.mags && mags_key != grad_key) {
    mags = device->buffer(CL_MEM_READ_WRITE, nvox * 16, "render gradient magnitudes");
    cl_guard("interleaving gradient magnitudes (kernels/raycast_prep.cl)", [&] {
      cl::Kernel mk = device->kernel("raycast_prep.cl", "raycast_magnitudes");
      mk.setArg(0, grads);
      mk.setArg(1, mags);
      mk.setArg(2, cl_int(s.grads));
      mk.setArg(3, cl_long(nvox));
      device->launch(mk, cl::NDRange(nvox), cl::NullRange, "kernel raycast_magnitudes");
      device->queue().finish();
    });
    mags_key = grad_key;
  }
}

namespace render_detail {

std::string raycast_source(const Setup& s) {
  return s.source + kernel_source("raycast.cl");
}

cl::Kernel setup_kernel(Device& device, const Setup& s, const char* file, const char* name,
                        const std::string& options) {
  // Without generated source the kernel comes through the device's usual path; with it the
  // source differs per expression, and so does the program cache's key.
  if (s.source.empty()) return device.kernel(file, name, options);
  cl::Program program = device.programs().get_source(file, s.source + kernel_source(file), options);
  return cl_guard(std::string("creating kernel ") + name + " from kernels/" + file,
                  [&] { return cl::Kernel(program, name); });
}

cl::Kernel raycast_kernel(Device& device, const Setup& s) {
  return setup_kernel(device, s, "raycast.cl", "raycast_render", s.options);
}

}  // namespace render_detail

std::optional<std::array<double, 4>> VolumeRenderer::occupied_sphere(
    const RenderSettings& settings) const {
  Setup s = render_detail::make_setup(impl_->grid, impl_->properties, settings);
  const std::vector<uint8_t> occ = render_detail::occupancy(impl_->ranges, s);
  return render_detail::occupied_sphere(impl_->grid, impl_->ranges, occ, s.params);
}

const Grid& VolumeRenderer::grid() const {
  return impl_->grid;
}

Image VolumeRenderer::render(const RenderSettings& settings) {
  Impl& m = *impl_;
  Setup s = render_detail::make_setup(m.grid, m.properties, settings);
  if (m.own) render_detail::set_own_grids(m.og, s);
  const bool materials = is_material_mode(settings.fusion);
  const cl::Buffer& props = m.values(materials);
  m.prepare_gradients(s, props);
  const bool images = m.use_images(s, settings.sampling);
  if (images) {
    m.prepare_images(s, materials);
    s.options += " -D VF_IMAGES=1";
  }
  Image img;
  img.width = settings.width;
  img.height = settings.height;
  const size_t npx = size_t(img.width) * img.height;
  // The frame: rgba, depth and sample counts on the host and the device.
  require_memory("render " + std::to_string(img.width) + "x" + std::to_string(img.height),
                 uint64_t(npx) * 24, uint64_t(npx) * 24, m.device.get());
  img.rgba.resize(npx * 4);
  img.depth.resize(npx);
  std::vector<int> counts(npx);
  // Occupancy of the bricks under this frame's materials or transfer functions.
  std::vector<uint8_t> occ = render_detail::occupancy(m.ranges, s);
  render_detail::fit_occupied(m.grid, settings, m.ranges, occ, s);
  if (!settings.skip_empty) s.params.brick = 0;
  // Device::buffer drops the host data of buffers under 16 bytes (it pads them): pad here.
  occ.resize(std::max<size_t>(occ.size(), 16), 0);
  s.voids = m.non_finite > 0 && !materials;  // the material modes read them as 0
  const int packet = render_detail::packet_rays(s, settings, m.device->info(), images,
                                                m.own ? size_t(m.og.values) : m.nvox);
  cl::Kernel k = packet ? render_detail::packet_kernel(*m.device, s, packet)
                        : render_detail::raycast_kernel(*m.device, s);
  cl_guard(
      packet ? "rendering (kernel raycast_packet)"
             : "rendering (kernel raycast_render " + s.options + ")",
      [&] {
        auto& q = m.device->queue();
        cl::Buffer params = m.device->buffer(CL_MEM_READ_ONLY | CL_MEM_COPY_HOST_PTR,
                                             sizeof s.params, "render parameters", &s.params);
        const std::vector<float> planar =
            packet ? render_detail::packet_table(s) : std::vector<float>();
        const std::vector<float>& table = packet ? planar : s.tf;
        cl::Buffer tf =
            m.device->buffer(CL_MEM_READ_ONLY | CL_MEM_COPY_HOST_PTR, table.size() * 4,
                             "transfer-function tables", const_cast<float*>(table.data()));
        cl::Buffer occupancy = m.device->buffer(CL_MEM_READ_ONLY | CL_MEM_COPY_HOST_PTR, occ.size(),
                                                "render brick occupancy", occ.data());
        cl::Buffer out = m.device->buffer(CL_MEM_WRITE_ONLY, npx * 16, "render image");
        cl::Buffer depth = m.device->buffer(CL_MEM_WRITE_ONLY, npx * 4, "render depth");
        cl::Buffer samples = m.device->buffer(CL_MEM_WRITE_ONLY, npx * 4, "render sample counts");
        // Without gradients the kernel never reads them; any valid buffer will do.
        const cl::Buffer& grads = s.grads && !s.otf ? m.grads : props;
        k.setArg(0, props);
        k.setArg(1, grads);
        k.setArg(2, tf);
        k.setArg(3, occupancy);
        k.setArg(4, params);
        k.setArg(5, out);
        k.setArg(6, depth);
        k.setArg(7, samples);
        if (packet) k.setArg(8, s.mags ? m.mags : props);
        if (images) {
          // Slot k reads the image of its property volume; unused slots a 1x1x1 dummy.
          for (int j = 0; j < VF_RC_MAX_PROPS; ++j)
            k.setArg(8 + j, j < s.slots ? m.prop_images[s.params.active[j]] : m.dummy);
          for (int j = 0; j < VF_RC_MAX_PROPS; ++j)
            k.setArg(8 + VF_RC_MAX_PROPS + j, j < s.grads ? m.grad_images[j] : m.dummy);
        }
        // 8x8 tiles keep neighbouring rays, which read the same voxels, on one core; a packet
        // work item takes 4x4 or 4x2 pixels, and a group of 4x4 items 16x16 or 16x8.
        const int tw = packet ? 4 : 1, th = packet == 16 ? 4 : packet == 8 ? 2 : 1;
        const size_t lw = packet ? 4 : 8, lh = packet ? 4 : 8;
        const size_t iw = (img.width + tw - 1) / tw, ih = (img.height + th - 1) / th;
        const size_t gw = (iw + lw - 1) / lw * lw, gh = (ih + lh - 1) / lh * lh;
        cl::Event ev;
        m.device->launch(k, cl::NDRange(gw, gh), cl::NDRange(lw, lh),
                         packet ? "kernel raycast_packet" : "kernel raycast_render", &ev);
        q.enqueueReadBuffer(out, CL_FALSE, 0, npx * 16, img.rgba.data());
        q.enqueueReadBuffer(depth, CL_FALSE, 0, npx * 4, img.depth.data());
        q.enqueueReadBuffer(samples, CL_TRUE, 0, npx * 4, counts.data());
        const auto t0 = ev.getProfilingInfo<CL_PROFILING_COMMAND_START>();
        const auto t1 = ev.getProfilingInfo<CL_PROFILING_COMMAND_END>();
        stats_.ms = (t1 - t0) * 1e-6;
      });
  stats_.samples = 0;
  stats_.images = images;
  stats_.packet = packet;
  for (int c : counts) stats_.samples += c;
  return img;
}

}  // namespace voxfuse
