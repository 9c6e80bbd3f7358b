// The scalar C++ reference of kernels/raycast.cl: the same march written out on the host,
// calling the same shared per-sample functions; the variant is chosen by a switch here
// (the kernel resolves it at build time). Tests compare the two.
#include <cmath>
#include <string>

#include "render/raycast/raycast_setup.hpp"
#include "voxfuse/errors.hpp"
#include "voxfuse/render.hpp"

// The variant hooks of common/fusion.h, resolved per call from the parameters.
#include "common/gradient.h"
#include "common/iso.h"
#include "common/shading.h"
static VfRgba vf_shade(const RaycastParams* p, VfRgba m, VfSurface k, VfVec3 g, const VfSample* s);
static vf_int vf_surfaces_on(const RaycastParams* p) {
  return p->surfaces;
}
static vf_int vf_decide_opp(const RaycastParams* p, const VfSample* s, const float* x,
                            const float* a, const float* c, vf_int n);
static void vf_decide_mpp(const RaycastParams* p, const VfSample* s, const float* x, const float* a,
                          const float* c, vf_int n, float* w);
#include "common/fusion_methods.h"

// The expression of the render in progress on this thread (the kernel has it compiled in).
static thread_local const voxfuse::DecisionExpr* t_expr = nullptr;

static VfRgba vf_shade(const RaycastParams* p, VfRgba m, VfSurface k, VfVec3 g, const VfSample* s) {
  return vf_shade_rgba(p, p->shade_model, p->point_lights, p->attenuate, p->depth_cueing, m, k, g,
                       s->view, s->wpos, s->depth);
}
static vf_int vf_decide_opp(const RaycastParams* p, const VfSample* s, const float* x,
                            const float* a, const float* c, vf_int n) {
  switch (p->decision) {
    case VF_DECISION_FIXED:
      return p->decision_index;
    case VF_DECISION_EXPR: {
      float v;
      voxfuse::eval_decision_expression(*t_expr, s->v, s->gmag, a, c, &v);
      return vf_x_index(v, n);
    }
    case VF_DECISION_RANGES:
      return vf_int(
          p->range_out[vf_range_row(p, s->v, s->gmag, a, c, p->range_rules, p->range_terms)][0]);
    default:
      return vf_argmax(x, n);
  }
}
static void vf_decide_mpp(const RaycastParams* p, const VfSample* s, const float* x, const float* a,
                          const float* c, vf_int n, float* w) {
  switch (p->decision) {
    case VF_DECISION_FIXED:
      for (vf_int i = 0; i < n; ++i) w[i] = p->weight[i];
      break;
    case VF_DECISION_PROPORTIONAL:
      vf_proportional(x, n, w);
      break;
    case VF_DECISION_EXPR:
      voxfuse::eval_decision_expression(*t_expr, s->v, s->gmag, a, c, w);
      vf_x_weights(x, n, w);
      break;
    case VF_DECISION_RANGES: {
      const vf_int r = vf_range_row(p, s->v, s->gmag, a, c, p->range_rules, p->range_terms);
      for (vf_int i = 0; i < n; ++i) w[i] = p->range_out[r][i];
      break;
    }
    default:
      vf_onehot(vf_argmax(x, n), n, w);
  }
}

namespace voxfuse {
namespace {

// The per-sample pipeline of p->fusion (the kernel's vf_sample_rgba). A switch over the
// enum without a default: a row added to the table without its case here fails the build
// (-Wswitch is an error in this file).
#pragma GCC diagnostic error "-Wswitch"
VfRgba sample_rgba(const RaycastParams* p, const float* tf, const VfSample* s, int n) {
  switch (static_cast<Fusion>(p->fusion)) {
    case Fusion::Composed:
      return vf_fuse_composed(p, s, n);
    case Fusion::GradientOpacity:
      return vf_fuse_gradient(p, s, n);
    case Fusion::ClassDecision:
      return vf_fuse_class(p, s, n);
    case Fusion::PF_OPP:
      return vf_pf_opp(p, tf, s, n, s->v);
    case Fusion::PF_MPP:
      return vf_pf_mpp(p, tf, s, n, s->v);
    case Fusion::PGF_OPP:
      return vf_pf_opp(p, tf, s, n, s->gmag);
    case Fusion::PGF_MPP:
      return vf_pf_mpp(p, tf, s, n, s->gmag);
    case Fusion::MF_OPP:
      return vf_mf_opp(p, tf, s, n);
    case Fusion::MF_MPP:
      return vf_mf_mpp(p, tf, s, n);
    case Fusion::SF_MPP:
      return vf_sf_mpp(p, tf, s, n);
    case Fusion::CF_OPP:
      return vf_cf_opp(p, tf, s, n);
    case Fusion::CF_MPP:
      return vf_cf_mpp(p, tf, s, n);
    case Fusion::Iso:  // marched by the surface loop, never sampled here
      break;
  }
  throw Error("render: fusion id " + std::to_string(p->fusion) + " has no per-sample pipeline");
}

// The expression of a render for this thread while it is in scope (the hooks read it).
struct ExprScope {
  const DecisionExpr* saved = t_expr;
  explicit ExprScope(const DecisionExpr* e) { t_expr = e; }
  ~ExprScope() { t_expr = saved; }
};

// The device's camera fit under CameraFit::Occupied (its brick occupancy from ranges); the
// reference itself reads every sample, so the brick size is left as it was.
void fit_as_device(const Grid& grid, const RenderSettings& settings,
                   const render_detail::BrickRanges& ranges, render_detail::Setup& su) {
  const int brick = su.params.brick;
  const std::vector<uint8_t> occ = render_detail::occupancy(ranges, su);
  render_detail::fit_occupied(grid, settings, ranges, occ, su);
  su.params.brick = brick;
}

// The march of every pixel's ray over values (nvox voxels a volume on one grid; own grids:
// the layout in su's own_* fields) and the gradient volumes grads.
Image march(render_detail::Setup& su, const std::vector<float>& values, size_t nvox,
            const std::vector<float>& grads, RenderStats* stats) {
  RaycastParams& p = su.params;
  const int n = su.slots;
  Image img;
  img.width = p.width;
  img.height = p.height;
  img.rgba.resize(size_t(p.width) * p.height * 4);
  img.depth.resize(size_t(p.width) * p.height);
  long long total = 0;
  for (int py = 0; py < p.height; ++py)
    for (int px = 0; px < p.width; ++px) {
      VfVec3 o, d;
      vf_camera_ray(&p, px, py, &o, &d);
      const VfVec3 ov = vf_xform(p.w2v, o, 1.0f), dv = vf_xform(p.w2v, d, 0.0f);
      VfRgba acc = vf_rgba(0, 0, 0, 0);
      float z = HUGE_VALF, t0, t1;
      if (vf_clip_box(&p, ov, dv, &t0, &t1)) {
        // Segments of step_vox voxels (the last one shorter), each sampled at its middle.
        const float vox_per_mm = vf_length(dv), dt = p.step_vox / vox_per_mm;
        const int steps = static_cast<int>(std::ceil((t1 - t0) / dt));
        VfSample s{};
        s.view = vf_scale(d, -1.0f);
        const float depth_per_mm = vf_dot(d, vf_load3(p.forward));
        const VfIsoLights iso_lights = {o, d, depth_per_mm,
                                        (p.point_lights ? VF_ISO_POINT : 0) |
                                            (p.attenuate ? VF_ISO_ATTEN : 0) |
                                            (p.depth_cueing ? VF_ISO_CUE : 0)};
        float prev_t = t0 - 0.5f * dt;
        for (int i = 0; i < steps && p.fusion == VF_FUSION_ISO; ++i) {
          // Iso-surfaces between consecutive samples (the kernel's VF_FUSION_ISO march).
          const float ta = t0 + i * dt, tb = vf_min(ta + dt, t1), tm = 0.5f * (ta + tb);
          vf_iso_gather(&p, values.data(), vf_lerp_at(&p, vf_add(ov, vf_scale(dv, tm))), long(nvox),
                        n, s.v);
          if (i == 0) {
            for (int k = 0; k < n; ++k) s.prev[k] = s.v[k];
            prev_t = tm;
          }
          vf_iso_segment(&p, values.data(), long(nvox), n, ov, dv, s.view, prev_t, s.prev, tm, s.v,
                         p.surfaces, iso_lights, &acc, &z);
          ++total;
          if (acc.a >= p.term_alpha) break;
          for (int k = 0; k < n; ++k) s.prev[k] = s.v[k];
          prev_t = tm;
        }
        for (int i = 0; i < steps && p.fusion != VF_FUSION_ISO; ++i) {
          const float ta = t0 + i * dt, tb = vf_min(ta + dt, t1), tm = 0.5f * (ta + tb);
          s.vpos = vf_add(ov, vf_scale(dv, tm));
          s.wpos = vf_add(o, vf_scale(d, tm));
          s.depth = tm * depth_per_mm;
          const VfLerp l = vf_lerp_at(&p, s.vpos);
          vf_gather_props(&p, values.data(), l, long(nvox), n, &s);
          if (p.grad_otf)
            vf_otf_grads(&p, values.data(), long(nvox), p.grad_method, p.grad_field, su.grads, &s);
          else
            vf_gather_grads(&p, grads.data(), l, long(nvox), su.grads, &s);
          if (su.grads && p.grad_field == VF_GFIELD_NORM) vf_spread_grads(&s, n);
          if (i == 0)
            for (int k = 0; k < n; ++k) s.prev[k] = s.v[k];
          s.dt_vox = (tm - prev_t) * vox_per_mm;
          const bool channels = p.fusion > VF_FUSION_CLASS;
          const VfRgba c = channels && vf_sample_void(&s, n) ? vf_rgba(0, 0, 0, 0)
                                                             : sample_rgba(&p, su.tf.data(), &s, n);
          vf_composite_as(p.shade_model, &acc, c, (tb - ta) / p.ref_mm);
          ++total;
          if (z == HUGE_VALF && acc.a >= p.depth_alpha) z = tm;
          if (acc.a >= p.term_alpha) break;  // early ray termination
          for (int k = 0; k < n; ++k) s.prev[k] = s.v[k];
          prev_t = tm;
        }
      }
      const VfRgba f = vf_finish(&p, acc);
      float* out = &img.rgba[(size_t(py) * p.width + px) * 4];
      out[0] = f.r, out[1] = f.g, out[2] = f.b, out[3] = f.a;
      img.depth[size_t(py) * p.width + px] = z;
    }
  if (stats) stats->samples = total;
  return img;
}

}  // namespace

Image render_reference(const Grid& grid, const std::vector<float>& planar, int properties,
                       const RenderSettings& settings, RenderStats* stats) {
  const size_t nvox = static_cast<size_t>(grid.voxels());
  if (properties < 1 || planar.size() != nvox * properties)
    throw Error("render: " + std::to_string(planar.size()) + " values for " +
                std::to_string(properties) + " volumes of " + std::to_string(nvox) + " voxels");
  render_detail::Setup su = render_detail::make_setup(grid, properties, settings);
  // Non-finite voxels as the device holds them: NaN in channels, 0 in probability volumes.
  const std::vector<float> uploaded =
      render_detail::device_values(planar, is_material_mode(settings.fusion));
  const std::vector<float>& values = uploaded.empty() ? planar : uploaded;
  RaycastParams& p = su.params;
  if (settings.camera.fit == CameraFit::Occupied)
    fit_as_device(
        grid, settings,
        render_detail::brick_ranges(grid, values.data(), properties, render_detail::kBrick), su);
  ExprScope scope(su.expr);
  // Gradient volumes by the method: of the density (material modes), of the channels' norm,
  // or of each channel. On the fly they serve only Eq. 9's |G| range.
  std::vector<float> grads;
  const int method = p.grad_method;
  if (su.grads && su.density) {
    grads = render_detail::gradient_reference(p, render_detail::density_reference(p, values).data(),
                                              method);
    render_detail::set_gradient_range(p, grads);
  } else if (su.grads && p.grad_field == VF_GFIELD_NORM) {
    grads = render_detail::gradient_reference(p, render_detail::norm_reference(p, values).data(),
                                              method);
  } else if (su.grads) {
    for (int k = 0; k < su.grads; ++k) {
      const auto g = render_detail::gradient_reference(p, values.data() + k * nvox, method);
      grads.insert(grads.end(), g.begin(), g.end());
    }
  }
  return march(su, values, nvox, grads, stats);
}

Image render_reference(const Grid& reference, const std::vector<Volume>& volumes,
                       const RenderSettings& settings, RenderStats* stats) {
  if (volumes.empty()) throw Error("render: no volumes");
  std::vector<Grid> grids;
  std::vector<float> planar;
  bool own = false;
  for (const Volume& v : volumes) {
    grids.push_back(v.grid);
    own = own || !(grid_difference(reference, v.grid) <= 1e-3);
    const std::vector<float> f = v.to_float();
    planar.insert(planar.end(), f.begin(), f.end());
  }
  const int n = int(volumes.size());
  if (!own) return render_reference(reference, planar, n, settings, stats);
  const render_detail::OwnGrids og = render_detail::own_grids(reference, grids);
  render_detail::Setup su = render_detail::make_setup(reference, n, settings);
  render_detail::set_own_grids(og, su);
  const std::vector<float> uploaded = render_detail::device_values(planar, false);
  const std::vector<float>& values = uploaded.empty() ? planar : uploaded;
  RaycastParams& p = su.params;
  if (settings.camera.fit == CameraFit::Occupied)
    fit_as_device(
        reference, settings,
        render_detail::own_brick_ranges(reference, og, values.data(), render_detail::kBrick), su);
  ExprScope scope(su.expr);
  // Each channel's gradient on its own grid, at its own offset (as the device's).
  std::vector<float> grads;
  if (su.grads && !p.grad_otf) {
    grads.resize(size_t(og.values) * 4);
    for (int k = 0; k < su.grads; ++k) {
      const RaycastParams q = render_detail::own_volume_params(p, og, k);
      const auto g = render_detail::gradient_reference(q, values.data() + og.at[k], p.grad_method);
      std::copy(g.begin(), g.end(), grads.begin() + og.at[k] * 4);
    }
  }
  return march(su, values, size_t(reference.voxels()), grads, stats);
}

}  // namespace voxfuse
