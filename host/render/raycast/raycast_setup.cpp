// RenderSettings -> RaycastParams: camera basis, world/voxel transforms, materials and their
// surface coefficients, lights, transfer-function tables and build options; shared by the
// device path and the reference.
#include "render/raycast/raycast_setup.hpp"

#include <algorithm>
#include <cmath>
#include <cstring>
#include <limits>

#include "common/decision.h"
#include "common/gradient.h"
#include "core/limits.hpp"
#include "voxfuse/errors.hpp"

namespace voxfuse::render_detail {

static_assert(sizeof(RaycastParams) == 3024 + 592, "RaycastParams must match the OpenCL layout");

namespace {

using V3 = std::array<double, 3>;
V3 sub(V3 a, V3 b) {
  return {a[0] - b[0], a[1] - b[1], a[2] - b[2]};
}
V3 mul(V3 a, double s) {
  return {a[0] * s, a[1] * s, a[2] * s};
}
V3 add(V3 a, V3 b) {
  return {a[0] + b[0], a[1] + b[1], a[2] + b[2]};
}
double dot(V3 a, V3 b) {
  return a[0] * b[0] + a[1] * b[1] + a[2] * b[2];
}
V3 cross(V3 a, V3 b) {
  return {a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]};
}
V3 normalize(V3 a) {
  return mul(a, 1.0 / std::sqrt(dot(a, a)));
}
void put(float* dst, V3 v, double w = 0) {
  for (int i = 0; i < 3; ++i) dst[i] = static_cast<float>(v[i]);
  dst[3] = static_cast<float>(w);
}

// Camera basis: eye, forward, and right / up scaled to half the image plane, fitted to the
// sphere f (centre, radius).
void set_camera(const RenderSettings& s, const std::array<double, 4>& f, RaycastParams& p) {
  const Camera& cam = s.camera;
  const V3 c = {f[0], f[1], f[2]};
  const double r = f[3];
  const double aspect = double(s.width) / s.height;
  const double half_v = std::tan(cam.fov_deg * M_PI / 360.0);
  V3 eye, fwd, up_hint = cam.up;
  if (cam.look_at) {
    eye = cam.eye;
    fwd = sub(cam.target, cam.eye);
    if (dot(fwd, fwd) == 0) throw Error("render: camera eye and target coincide");
    fwd = normalize(fwd);
  } else {
    // Orbit: azimuth 0 looks along +y with +z up; positive elevation looks down.
    const double az = cam.azimuth_deg * M_PI / 180, el = cam.elevation_deg * M_PI / 180;
    const V3 back = {std::sin(az) * std::cos(el), -std::cos(az) * std::cos(el), std::sin(el)};
    const double fit = r / std::sin(std::atan(half_v * std::min(1.0, aspect))) / cam.zoom;
    const double dist = cam.distance_mm > 0 ? cam.distance_mm : (cam.orthographic ? 2 * r : fit);
    eye = add(c, mul(back, dist));
    fwd = mul(back, -1);
    up_hint = {0, 0, 1};
  }
  V3 right = cross(fwd, up_hint);
  if (dot(right, right) < 1e-12) right = cross(fwd, V3{0, 1, 0});  // looking along the up hint
  right = normalize(right);
  const V3 up = cross(right, fwd);
  double hv = half_v;
  if (cam.orthographic) hv = cam.ortho_height_mm > 0 ? cam.ortho_height_mm / 2 : r / cam.zoom;
  put(p.eye, eye);
  put(p.forward, fwd);
  put(p.right, mul(right, hv * aspect));
  put(p.up, mul(up, hv));
  p.ortho = cam.orthographic ? 1 : 0;
  // Lights are given in the camera frame: x right, y up, z toward the viewer.
  if (s.lights.size() > VF_RC_MAX_LIGHTS) throw Error("render: at most 4 lights");
  p.lights = static_cast<vf_int>(s.lights.size());
  for (size_t l = 0; l < s.lights.size(); ++l) {
    const auto& d = s.lights[l].direction;
    V3 w = add(add(mul(right, d[0]), mul(up, d[1])), mul(fwd, -d[2]));
    if (!s.lights[l].point && dot(w, w) == 0)
      throw Error("render: light " + std::to_string(l) + " has no direction");
    if (s.lights[l].point) {
      // A position: the eye (or image-plane centre) plus the camera-frame offset, in mm.
      const auto& q = s.lights[l].position;
      put(p.light_dir[l], add(eye, add(add(mul(right, q[0]), mul(up, q[1])), mul(fwd, -q[2]))), 1);
      p.point_lights = 1;
    } else {
      put(p.light_dir[l], normalize(w));
    }
    for (int k = 0; k < 3; ++k) p.light_col[l][k] = s.lights[l].colour[k];
  }
  // Depth cueing over [near, far] along the view direction; by default the fitted region's
  // bounding sphere.
  if (s.depth_cue > 0) {
    const double cd = dot(sub(c, eye), fwd);
    const bool fit = !(s.cue_far_mm > s.cue_near_mm);
    if (!fit && s.cue_near_mm < 0) throw Error("render: depth cueing near must be >= 0");
    const double near = fit ? std::max(0.0, cd - r) : s.cue_near_mm;
    const double far = fit ? cd + r : s.cue_far_mm;
    p.cue[0] = static_cast<float>(near);
    p.cue[1] = static_cast<float>(1.0 / std::max(far - near, 1e-6));
    p.cue[2] = std::min(1.0f, s.depth_cue);
    p.depth_cueing = 1;
  }
}

// w2v = inverse affine (3x4); g2w = its linear part transposed (A^-T) for gradients.
void set_transforms(const Grid& g, RaycastParams& p) {
  const auto& A = g.affine;
  const double a = A[0], b = A[1], c = A[2], d = A[4], e = A[5], f = A[6], h = A[8], i = A[9],
               k = A[10];
  const double det = a * (e * k - f * i) - b * (d * k - f * h) + c * (d * i - e * h);
  if (!(std::fabs(det) > 1e-12)) throw Error("render: the grid's affine is singular");
  const double inv[9] = {(e * k - f * i) / det, (c * i - b * k) / det, (b * f - c * e) / det,
                         (f * h - d * k) / det, (a * k - c * h) / det, (c * d - a * f) / det,
                         (d * i - e * h) / det, (b * h - a * i) / det, (a * e - b * d) / det};
  for (int r = 0; r < 3; ++r) {
    double t = 0;
    for (int col = 0; col < 3; ++col) {
      p.w2v[4 * r + col] = static_cast<float>(inv[3 * r + col]);
      p.g2w[4 * r + col] = static_cast<float>(inv[3 * col + r]);
      t += inv[3 * r + col] * A[4 * col + 3];
    }
    p.w2v[4 * r + 3] = static_cast<float>(-t);
    p.g2w[4 * r + 3] = 0;
  }
}

// Table `slot` sampled from tf at VF_TF_SIZE values over its point range.
// Value shading replaces the colour by the grey of the value's place in the range; constant
// opacity (>= 0) replaces every opacity above 0.
void fill_table(const TransferFunction& tf, int slot, const std::string& what, Setup& s,
                bool grey = false, float constant = -1) {
  if (tf.points.empty()) throw Error("render: " + what + " has no points");
  for (size_t i = 1; i < tf.points.size(); ++i)
    if (!(tf.points[i].value >= tf.points[i - 1].value))
      throw Error("render: " + what + " points are not sorted by value");
  float lo = tf.points.front().value, hi = tf.points.back().value;
  if (!(hi > lo)) hi = lo + 1;
  s.params.tf_range[slot][0] = lo;
  s.params.tf_range[slot][1] = float(VF_TF_SIZE - 1) / (hi - lo);
  for (int e = 0; e < VF_TF_SIZE; ++e) {
    auto c = tf.eval(lo + (hi - lo) * e / float(VF_TF_SIZE - 1));
    if (grey) c[0] = c[1] = c[2] = e / float(VF_TF_SIZE - 1);
    if (constant >= 0) c[3] = c[3] > 0 ? constant : 0;
    std::copy(c.begin(), c.end(), &s.tf[(size_t(slot) * VF_TF_SIZE + e) * 4]);
  }
}

// The decision's own checks and data: expression source, or range table parameters and
// their -D counts.
void set_decision(const RenderSettings& st, int properties, Setup& s) {
  RaycastParams& p = s.params;
  const bool user = st.decision == Decision::Expression || st.decision == Decision::Ranges;
  if (!user) return;
  const char* what = st.decision == Decision::Expression ? "expression" : "range table";
  const std::string method = fusion_name(st.fusion);
  const unsigned reads = decision_inputs(st.fusion);
  if (reads == 0)
    throw Error("render: a decision " + std::string(what) +
                " needs one of the nine fusion "
                "methods (" +
                method + " takes no decision)");
  const int n = st.decision == Decision::Expression ? st.expression.inputs : st.ranges.inputs;
  const bool mpp = st.decision == Decision::Expression ? st.expression.mpp : st.ranges.mpp;
  const unsigned uses = st.decision == Decision::Expression ? st.expression.uses : st.ranges.uses;
  if (n == 0) throw Error(std::string("render: decision ") + what + " is missing");
  if (n != properties)
    throw Error(std::string("render: the decision ") + what + " is for " + std::to_string(n) +
                " inputs, the study has " + std::to_string(properties));
  if (mpp != is_mpp(st.fusion))
    throw Error(std::string("render: the decision ") + what + " is " + (mpp ? "MPP" : "OPP") +
                " but " + method + " is " + (mpp ? "OPP" : "MPP"));
  if (uses & ~reads)
    throw Error(std::string("render: the decision ") + what + " reads " +
                decision_input_names(uses & ~reads) + " but " + method + "'s decision reads " +
                decision_input_names(reads));
  s.colours = (uses & VF_RD_C) != 0;
  if (st.decision == Decision::Expression) {
    s.source = emit_decision_opencl(st.expression);
    s.expr = &st.expression;
    return;
  }
  const RangeTable& t = st.ranges;
  if (t.rules.size() > VF_RANGE_MAX_RULES)
    throw Error("render: at most " + std::to_string(VF_RANGE_MAX_RULES) + " range rules");
  int terms = 1;
  for (const auto& r : t.rules) {
    if (r.when.empty() || r.when.size() > VF_RANGE_MAX_TERMS)
      throw Error("render: a range rule needs 1 to " + std::to_string(VF_RANGE_MAX_TERMS) +
                  " intervals");
    terms = std::max(terms, int(r.when.size()));
  }
  p.range_rules = static_cast<vf_int>(t.rules.size());
  p.range_terms = terms;
  auto put_result = [&](const RangeRule& r, int row) {
    if (mpp) {
      if (r.weights.size() != size_t(n)) throw Error("render: a range rule needs n weights");
      for (int i = 0; i < n; ++i) p.range_out[row][i] = r.weights[i];
    } else {
      if (r.select < 0 || r.select >= n) throw Error("render: a range rule selects no input");
      p.range_out[row][0] = float(r.select);
    }
  };
  for (size_t r = 0; r < t.rules.size(); ++r) {
    for (int k = 0; k < terms; ++k) {
      // Unused terms repeat the first one, so every rule tests `terms` intervals.
      const auto& term = t.rules[r].when[size_t(k) < t.rules[r].when.size() ? k : 0];
      if (term.slot < 0 || term.slot >= n || term.kind < 0 || term.kind > VF_IN_BLUE)
        throw Error("render: a range interval names no input");
      p.range_in[r][k] = term.kind * VF_RC_MAX_PROPS + term.slot;
      p.range_lo[r][k] = term.lo;
      p.range_hi[r][k] = term.hi;
    }
    put_result(t.rules[r], int(r));
  }
  put_result(t.fallback, int(t.rules.size()));
  s.options += " -D VF_RANGE_RULES=" + std::to_string(t.rules.size()) +
               " -D VF_RANGE_TERMS=" + std::to_string(terms);
}

// One material's coefficients: finite, >= 0, shininess > 0.
void check_surface(const Surface& k, const std::string& what) {
  const float c[4] = {k.ka, k.kd, k.ks, k.shininess};
  const char* names[4] = {"ka", "kd", "ks", "shininess"};
  for (int e = 0; e < 4; ++e) {
    if (!std::isfinite(c[e]) || c[e] < 0 || (e == 3 && !(c[e] > 0)))
      throw Error("render: " + what + " " + names[e] + " must be finite and " +
                  (e == 3 ? "positive" : ">= 0") + ", got " + std::to_string(c[e]));
  }
}

// Per-slot surface coefficients: slot i gets those of its property volume (the cluster's
// ka.. when the settings give none). Only a lit variant with a slot whose coefficients differ
// from the cluster's reads them (-D VF_SURFACES=1), so the default keeps its program.
void set_surfaces(const RenderSettings& st, int properties, bool lit, Setup& s) {
  RaycastParams& p = s.params;
  if (!st.surfaces.empty() && st.surfaces.size() != size_t(properties))
    throw Error("render: " + std::to_string(st.surfaces.size()) + " surfaces for " +
                std::to_string(properties) + " volumes");
  for (size_t k = 0; k < st.surfaces.size(); ++k)
    check_surface(st.surfaces[k], "surface " + std::to_string(k));
  const Surface cluster{st.ka, st.kd, st.ks, st.shininess};
  bool differ = false;
  for (int i = 0; i < s.slots; ++i) {
    const Surface& k = st.surfaces.empty() ? cluster : st.surfaces[p.active[i]];
    p.surface[i][0] = k.ka;
    p.surface[i][1] = k.kd;
    p.surface[i][2] = k.ks;
    p.surface[i][3] = k.shininess;
    differ = differ || k.ka != cluster.ka || k.kd != cluster.kd || k.ks != cluster.ks ||
             k.shininess != cluster.shininess;
  }
  p.surfaces = lit && differ ? 1 : 0;
}

// Every number of the settings against the range table (core/limits.hpp), so no NaN, inf or
// absurd value reaches the kernels: "render: camera azimuth: nan is not a finite number".
void check_numbers(const RenderSettings& st) {
  using namespace limits;
  auto need = [](const std::string& what, double v, const Range& r) {
    require("render: " + what, v, r);
  };
  auto need3 = [&](const std::string& what, const auto& v, const Range& r) {
    for (size_t i = 0; i < v.size(); ++i) need(what + "[" + std::to_string(i) + "]", v[i], r);
  };
  need("width", st.width, kImageSide);
  need("height", st.height, kImageSide);
  const Camera& c = st.camera;
  need("camera azimuth", c.azimuth_deg, kAzimuth);
  need("camera elevation", c.elevation_deg, kElevation);
  need("camera fov", c.fov_deg, kFov);
  need("camera zoom", c.zoom, kZoom);
  if (c.distance_mm != 0) need("camera distance", c.distance_mm, kDistance);
  if (c.ortho_height_mm != 0) need("camera ortho height", c.ortho_height_mm, kDistance);
  need3("camera eye", c.eye, kPosition);
  need3("camera target", c.target, kPosition);
  need3("camera up", c.up, kDirection);
  for (size_t l = 0; l < st.lights.size(); ++l) {
    const std::string w = "light " + std::to_string(l);
    need3(w + " direction", st.lights[l].direction, kDirection);
    need3(w + " position", st.lights[l].position, kPosition);
    need3(w + " colour", st.lights[l].colour, kCoefficient);
  }
  need3("attenuation", st.attenuation, kAttenuation);
  need("depth cue", st.depth_cue, kDepthCue);
  need("depth cue near", st.cue_near_mm, kPosition);
  need("depth cue far", st.cue_far_mm, kPosition);
  need("hybrid gradient", st.hybrid_gradient, kHybridGradient);
  need("step", st.step_vox, kStep);
  if (st.ref_mm != 0) need("reference length", st.ref_mm, kRefLength);
  // Early termination past 1 means none.
  need("early termination", st.term_alpha, Range{0, 2, true, false});
  need("depth alpha", st.depth_alpha, kAlpha);
  need("class slope", st.class_slope, kClassSlope);
  need("iso", st.iso, kRenderIso);
  need("iso steps", st.iso_steps, kIsoSteps);
  need3("background", st.background, kUnit);
  need3("weights", st.weights, kWeight);
  for (float a : st.constant_opacity)
    if (a >= 0 || !std::isfinite(a)) need("constant opacity", a, kUnit);
  for (size_t k = 0; k < st.materials.size(); ++k) {
    need3("material " + std::to_string(k) + " colour", st.materials[k].colour, kUnit);
    need("material " + std::to_string(k) + " opacity", st.materials[k].opacity, kUnit);
  }
}

// Validation: every check of the settings against the volumes that needs no table built,
// in the order the settings are read (a transfer function, the surfaces and a decision are
// checked as they are filled).
float constant_opacity(const RenderSettings& st, int k) {
  return st.constant_opacity.empty() ? -1.0f : st.constant_opacity[k];
}

bool is_lit(const RenderSettings& st) {
  const ShadingModel model = st.shading ? st.model : ShadingModel::EmissionAbsorption;
  return model == ShadingModel::Phong || model == ShadingModel::Hybrid;
}

void validate(int properties, const RenderSettings& st) {
  check_numbers(st);
  const ShadingModel model = st.shading ? st.model : ShadingModel::EmissionAbsorption;
  if (st.attenuation != std::array<float, 3>{1, 0, 0}) {
    const auto& a = st.attenuation;
    if (!(a[0] >= 0 && a[1] >= 0 && a[2] >= 0 && a[0] + a[1] + a[2] > 0))
      throw Error("render: attenuation a, b, c must be >= 0 and not all 0");
  }
  if (!st.constant_opacity.empty() && st.constant_opacity.size() != size_t(properties))
    throw Error("render: " + std::to_string(st.constant_opacity.size()) +
                " constant opacities for " + std::to_string(properties) + " volumes");
  for (float a : st.constant_opacity)
    if (!(a <= 1)) throw Error("render: constant opacity must be at most 1");
  check_surface(Surface{st.ka, st.kd, st.ks, st.shininess}, "shading");
  const std::string K = std::to_string(properties);
  const FusionInfo& method = fusion_info(st.fusion);
  if (method.objects == VF_FO_MATERIALS) {
    if (st.materials.size() != size_t(properties))
      throw Error("render: " + std::to_string(st.materials.size()) + " materials for " + K +
                  " probability volumes");
    int visible = 0;
    for (int k = 0; k < properties; ++k) {
      const float c = constant_opacity(st, k);
      if (!((c >= 0 ? c : st.materials[k].opacity) > 0)) continue;
      if (visible == VF_RC_MAX_PROPS) throw Error("render: at most 8 visible materials");
      ++visible;
    }
    if (visible == 0) throw Error("render: every material is transparent (opacity 0)");
    // A surface has no inside to emit from: emission-only and hybrid are volume models.
    if (st.fusion == Fusion::Iso && model != ShadingModel::Phong &&
        model != ShadingModel::EmissionAbsorption)
      throw Error("render: iso surfaces take Phong or emission-absorption shading");
    return;
  }
  if (properties > VF_RC_MAX_PROPS) throw Error("render: at most 8 channels, got " + K);
  if (st.tfs.size() != size_t(properties))
    throw Error("render: " + std::to_string(st.tfs.size()) + " transfer functions for " + K +
                " channels");
  // The max and proportional decisions compare the channels' |g|: with the norm's one
  // gradient they would always pick slot 0 (or weigh all alike). A fixed choice, an
  // expression or a range table may still read the norm's |g| (g1 .. gn, all equal).
  const bool compares_g =
      st.decision == Decision::MaxProperty || st.decision == Decision::Proportional;
  if (method.key == VF_FK_GRAD && st.gradient_of_norm && compares_g)
    throw Error(std::string("render: P&GF fusion's ") + decision_name(st.decision) +
                " decision compares per-channel gradient magnitudes; the gradient of the "
                "norm (gradient_of_norm) gives every channel the same one");
  if (st.decision == Decision::Fixed) {
    if (st.fixed_index < 0 || st.fixed_index >= properties)
      throw Error("render: fixed index " + std::to_string(st.fixed_index) + " outside 0.." +
                  std::to_string(properties - 1));
    if (!st.weights.empty()) {
      if (st.weights.size() != size_t(properties))
        throw Error("render: " + std::to_string(st.weights.size()) + " weights for " + K +
                    " channels");
      double sum = 0;
      for (float w : st.weights) sum += std::max(0.0f, w);
      if (!(sum > 0)) throw Error("render: the fixed weights sum to zero");
    }
  }
}

// Filling: the kernel's parameters, slots and tables from validated settings.
void fill(const Grid& grid, int properties, const RenderSettings& st, Setup& s) {
  RaycastParams& p = s.params;
  for (int a = 0; a < 3; ++a) p.dims[a] = static_cast<vf_int>(grid.dims[a]);
  p.width = st.width;
  p.height = st.height;
  set_transforms(grid, p);
  set_camera(st, st.camera.fit == CameraFit::Sphere ? st.camera.fit_sphere : grid_sphere(grid), p);
  p.step_vox = st.step_vox;
  const auto& sp = grid.spacing;
  p.ref_mm = static_cast<float>(st.ref_mm > 0 ? st.ref_mm : std::min({sp[0], sp[1], sp[2]}));
  p.term_alpha = st.term_alpha;
  p.depth_alpha = st.depth_alpha;
  p.class_slope = st.class_slope > 0 ? st.class_slope : 1.0f;
  const ShadingModel model = st.shading ? st.model : ShadingModel::EmissionAbsorption;
  const bool lit = is_lit(st);
  p.shade = lit ? 1.0f : 0.0f;
  p.shade_model = static_cast<vf_int>(model);
  if (model == ShadingModel::EmissionOnly) p.term_alpha = 2;  // nothing hides what lies behind
  if (model == ShadingModel::Hybrid) p.hybrid_inv_g = 1.0f / st.hybrid_gradient;
  if (st.attenuation != std::array<float, 3>{1, 0, 0}) {
    for (int k = 0; k < 3; ++k) p.atten[k] = st.attenuation[k];
    p.attenuate = 1;
  }
  p.grad_method = static_cast<vf_int>(st.gradient);
  p.grad_otf = st.gradient_on_the_fly ? 1 : 0;
  p.ka = st.ka, p.kd = st.kd, p.ks = st.ks, p.shininess = st.shininess;
  for (int k = 0; k < 4; ++k) p.background[k] = st.background[k];
  p.fusion = static_cast<vf_int>(st.fusion);
  p.decision = static_cast<vf_int>(st.decision);
  s.tf.assign(size_t(VF_RC_MAX_PROPS + 1) * VF_TF_SIZE * 4, 0.0f);
  const FusionInfo& method = fusion_info(st.fusion);
  // Gradient volumes: the row says whether the method reads them unlit too.
  const bool grads = method.grads == VF_FG_ALWAYS || (method.grads == VF_FG_LIT && lit);
  if (method.objects == VF_FO_MATERIALS) {
    // Materials: only the visible ones become slots (a transparent one is never sampled).
    for (int k = 0; k < properties; ++k) {
      const float c = constant_opacity(st, k);
      const float opacity = c >= 0 ? c : st.materials[k].opacity;
      if (!(opacity > 0)) continue;
      p.active[s.slots] = k;
      for (int ch = 0; ch < 3; ++ch)
        p.material[s.slots][ch] = st.grey_value ? 1.0f : st.materials[k].colour[ch];
      p.material[s.slots][3] = std::min(1.0f, opacity);
      ++s.slots;
    }
    if (st.fusion == Fusion::Iso) {
      // Surfaces read only the probabilities: normals come from p_k's own gradient.
      p.iso = st.iso;
      p.iso_steps = st.iso_steps;
    } else {
      s.density = true;
      s.grads = grads ? 1 : 0;
      p.grad_field = VF_GFIELD_DENSITY;
    }
  } else {
    // Channels: every one is a slot with its own transfer function.
    s.slots = properties;
    for (int k = 0; k < properties; ++k) {
      p.active[k] = k;
      fill_table(st.tfs[k], k, "transfer function " + std::to_string(k), s, st.grey_value,
                 constant_opacity(st, k));
    }
    if (method.study_tf)
      fill_table(st.study_tf, VF_TF_GLOBAL, "the study transfer function", s, st.grey_value);
    // Per component: one gradient per channel; of the norm: one, shared by every slot.
    p.grad_field = st.gradient_of_norm ? VF_GFIELD_NORM : VF_GFIELD_CHANNELS;
    s.grads = grads ? (st.gradient_of_norm ? 1 : properties) : 0;
    if (st.decision == Decision::Fixed) {
      p.decision_index = st.fixed_index;
      if (!st.weights.empty()) {
        double sum = 0;
        for (float w : st.weights) sum += std::max(0.0f, w);
        for (int k = 0; k < properties; ++k)
          p.weight[k] = static_cast<float>(std::max(0.0f, st.weights[k]) / sum);
      } else {
        for (int k = 0; k < properties; ++k) p.weight[k] = 1.0f / properties;
      }
    }
  }
  p.props = s.slots;
  set_surfaces(st, properties, lit, s);
}

// The program's build options: the pipeline's -D values; only what differs from the default
// pipeline is named, so its program keeps its key.
void build_options(Setup& s) {
  const RaycastParams& p = s.params;
  s.options = "-D VF_NPROPS=" + std::to_string(s.slots) +
              " -D VF_NGRAD=" + std::to_string(s.grads) +
              " -D VF_FUSION=" + std::to_string(p.fusion) +
              " -D VF_DECISION=" + std::to_string(p.decision) + shading_options(p);
  if (p.surfaces) s.options += " -D VF_SURFACES=1";
  if (s.grads > 0) {
    if (p.grad_method != VF_GRAD_SOBEL)
      s.options += " -D VF_GRAD_METHOD=" + std::to_string(p.grad_method);
    // The kernel infers the density from the fusion; only the norm is named.
    if (p.grad_field == VF_GFIELD_NORM)
      s.options += " -D VF_GRAD_FIELD=" + std::to_string(p.grad_field);
    if (p.grad_otf) s.options += " -D VF_GRAD_OTF=1";
  }
  s.otf = s.grads > 0 && p.grad_otf;
}

}  // namespace

std::string shading_options(const RaycastParams& p) {
  std::string o = " -D VF_SHADING=" + std::to_string(p.shade_model);
  if (p.point_lights) o += " -D VF_POINT_LIGHTS=1";
  if (p.attenuate) o += " -D VF_ATTEN=1";
  if (p.depth_cueing) o += " -D VF_DEPTH_CUE=1";
  return o;
}

std::array<double, 4> grid_sphere(const Grid& g) {
  const V3 c = g.world((g.dims[0] - 1) / 2.0, (g.dims[1] - 1) / 2.0, (g.dims[2] - 1) / 2.0);
  double r = 0;
  for (int k = 0; k < 8; ++k) {
    const V3 w = g.world(k & 1 ? g.dims[0] - 0.5 : -0.5, k & 2 ? g.dims[1] - 0.5 : -0.5,
                         k & 4 ? g.dims[2] - 0.5 : -0.5);
    r = std::max(r, std::sqrt(dot(sub(w, c), sub(w, c))));
  }
  return {c[0], c[1], c[2], r};
}

RaycastParams camera_params(const Grid& grid, const RenderSettings& st) {
  RaycastParams p{};
  p.width = st.width;
  p.height = st.height;
  set_camera(st, st.camera.fit == CameraFit::Sphere ? st.camera.fit_sphere : grid_sphere(grid), p);
  return p;
}

std::optional<std::array<double, 4>> occupied_sphere(const Grid& g, const BrickRanges& r,
                                                     const std::vector<uint8_t>& occ,
                                                     const RaycastParams& p) {
  for (int a = 0; a < 3; ++a)
    if (!(p.occ_lo[a] < p.occ_hi[a])) return std::nullopt;
  const V3 c = g.world((p.occ_lo[0] + p.occ_hi[0]) / 2.0, (p.occ_lo[1] + p.occ_hi[1]) / 2.0,
                       (p.occ_lo[2] + p.occ_hi[2]) / 2.0);
  // Each occupied brick's corners, clipped to the occupied box as occupancy() clips it.
  auto edge = [&](int a, int b) {
    return std::clamp(double(b) * r.brick, double(p.occ_lo[a]), double(p.occ_hi[a]));
  };
  double radius = 0;
  for (int z = 0; z < r.bdims[2]; ++z)
    for (int y = 0; y < r.bdims[1]; ++y)
      for (int x = 0; x < r.bdims[0]; ++x) {
        if (!occ[x + size_t(r.bdims[0]) * (y + size_t(r.bdims[1]) * z)]) continue;
        for (int k = 0; k < 8; ++k) {
          const V3 w =
              g.world(edge(0, x + (k & 1)), edge(1, y + (k >> 1 & 1)), edge(2, z + (k >> 2 & 1)));
          radius = std::max(radius, std::sqrt(dot(sub(w, c), sub(w, c))));
        }
      }
  return std::array<double, 4>{c[0], c[1], c[2], radius};
}

void fit_occupied(const Grid& grid, const RenderSettings& st, const BrickRanges& ranges,
                  const std::vector<uint8_t>& occ, Setup& s) {
  if (st.camera.fit != CameraFit::Occupied) return;
  if (const auto f = occupied_sphere(grid, ranges, occ, s.params)) set_camera(st, *f, s.params);
}

void grid_transforms(const Grid& grid, RaycastParams& p) {
  set_transforms(grid, p);
}

Setup make_setup(const Grid& grid, int properties, const RenderSettings& st) {
  validate(properties, st);
  Setup s;
  fill(grid, properties, st, s);
  build_options(s);
  set_decision(st, properties, s);  // checks and fills the decision, adds its options
  return s;
}

}  // namespace voxfuse::render_detail

namespace voxfuse {

void drop_transparent(std::vector<std::string>& volumes, std::vector<Material>& materials) {
  if (volumes.size() != materials.size())
    throw Error("render: " + std::to_string(materials.size()) + " materials for " +
                std::to_string(volumes.size()) + " probability volumes");
  std::vector<std::string> v;
  std::vector<Material> m;
  for (size_t k = 0; k < volumes.size(); ++k)
    if (materials[k].opacity > 0) v.push_back(volumes[k]), m.push_back(materials[k]);
  if (v.empty()) return;
  volumes = std::move(v);
  materials = std::move(m);
}

}  // namespace voxfuse

namespace voxfuse::render_detail {

std::vector<float> density_reference(const RaycastParams& p, const std::vector<float>& planar) {
  const long n = long(p.dims[0]) * p.dims[1] * p.dims[2];
  std::vector<float> d(n);
  for (long i = 0; i < n; ++i) d[i] = vf_density_at(&p, planar.data(), n, i);
  return d;
}

std::vector<float> norm_reference(const RaycastParams& p, const std::vector<float>& planar) {
  const long n = long(p.dims[0]) * p.dims[1] * p.dims[2];
  std::vector<float> d(n);
  for (long i = 0; i < n; ++i) d[i] = vf_norm_at(&p, planar.data(), n, i);
  return d;
}

std::vector<float> gradient_reference(const RaycastParams& p, const float* volume, int method) {
  std::vector<float> g(size_t(p.dims[0]) * p.dims[1] * p.dims[2] * 4);
  size_t i = 0;
  for (int z = 0; z < p.dims[2]; ++z)
    for (int y = 0; y < p.dims[1]; ++y)
      for (int x = 0; x < p.dims[0]; ++x, i += 4)
        vf_gradient_at(&p, volume, method, x, y, z, &g[i]);
  return g;
}

std::vector<float> sobel_reference(const RaycastParams& p, const float* volume) {
  return gradient_reference(p, volume, VF_GRAD_SOBEL);
}

std::vector<float> device_values(const std::vector<float>& planar, bool materials) {
  const auto bad = [](float v) { return !std::isfinite(v); };
  if (std::none_of(planar.begin(), planar.end(), bad)) return {};
  std::vector<float> out = planar;
  const float empty = materials ? 0.0f : std::numeric_limits<float>::quiet_NaN();
  for (float& v : out)
    if (bad(v)) v = empty;
  return out;
}

void set_gradient_range(RaycastParams& p, const std::vector<float>& grad4) {
  float lo = HUGE_VALF, hi = -HUGE_VALF;
  for (size_t i = 3; i < grad4.size(); i += 4) {
    lo = std::min(lo, grad4[i]);
    hi = std::max(hi, grad4[i]);
  }
  p.gmin = grad4.empty() ? 0 : lo;
  p.gmax = grad4.empty() ? 0 : hi;
}

}  // namespace voxfuse::render_detail
