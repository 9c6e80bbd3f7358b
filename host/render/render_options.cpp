// Names and parsing of fusion methods and decision functions, 1D transfer-function
// evaluation, and the default materials of the kidney phantom.
#include <algorithm>
#include <cctype>

#include "voxfuse/errors.hpp"
#include "voxfuse/phantom.hpp"
#include "voxfuse/render.hpp"

namespace voxfuse {
namespace {

constexpr const char* kFusionNames[] = {"composed", "gradient", "class",  "PF-OPP", "PF-MPP",
                                        "P&GF-OPP", "P&GF-MPP", "MF-OPP", "MF-MPP", "SF-MPP",
                                        "CF-OPP",   "CF-MPP",   "iso"};
constexpr const char* kDecisionNames[] = {"max", "proportional", "fixed", "expression", "ranges"};

// Lower case without '-', '_', '&' and spaces, so "P&GF-OPP", "pgf_opp" and "PGFOPP" agree.
std::string squash(const std::string& s) {
  std::string out;
  for (unsigned char c : s)
    if (c != '-' && c != '_' && c != '&' && c != ' ') out += char(std::tolower(c));
  return out;
}

}  // namespace

const char* fusion_name(Fusion f) {
  return kFusionNames[static_cast<int>(f)];
}

Fusion parse_fusion(const std::string& name) {
  const std::string want = squash(name);
  for (int k = 0; k < 13; ++k)
    if (squash(kFusionNames[k]) == want) return static_cast<Fusion>(k);
  if (want == "composedgradient" || want == "gradientopacity") return Fusion::GradientOpacity;
  if (want == "classdecision") return Fusion::ClassDecision;
  if (want == "isosurface" || want == "surface" || want == "surfaces") return Fusion::Iso;
  throw Error("unknown fusion mode \"" + name +
              "\" (expected composed, gradient, class, PF-OPP, PF-MPP, P&GF-OPP, P&GF-MPP, "
              "MF-OPP, MF-MPP, SF-MPP, CF-OPP, CF-MPP or iso)");
}

bool is_material_mode(Fusion f) {
  return static_cast<int>(f) <= 2 || f == Fusion::Iso;
}

const char* shading_model_name(ShadingModel m) {
  constexpr const char* kNames[] = {"emission-absorption", "phong", "emission", "hybrid"};
  return kNames[static_cast<int>(m)];
}

ShadingModel parse_shading_model(const std::string& name) {
  const std::string want = squash(name);
  if (want == "emissionabsorption" || want == "volume" || want == "ea")
    return ShadingModel::EmissionAbsorption;
  if (want == "phong" || want == "surface") return ShadingModel::Phong;
  if (want == "emission" || want == "emissiononly") return ShadingModel::EmissionOnly;
  if (want == "hybrid") return ShadingModel::Hybrid;
  throw Error("unknown shading model \"" + name +
              "\" (expected phong, emission-absorption, emission or hybrid)");
}

const char* gradient_method_name(GradientMethod m) {
  constexpr const char* kNames[] = {"sobel", "central", "forward", "backward"};
  return kNames[static_cast<int>(m)];
}

GradientMethod parse_gradient_method(const std::string& name) {
  const std::string want = squash(name);
  for (int k = 0; k < 4; ++k)
    if (want == gradient_method_name(GradientMethod(k))) return GradientMethod(k);
  throw Error("unknown gradient method \"" + name +
              "\" (expected sobel, central, forward or backward)");
}

const char* sampling_name(Sampling s) {
  constexpr const char* kNames[] = {"auto", "buffers", "images"};
  return kNames[static_cast<int>(s)];
}

Sampling parse_sampling(const std::string& name) {
  const std::string want = squash(name);
  for (int k = 0; k < 3; ++k)
    if (want == sampling_name(Sampling(k))) return Sampling(k);
  throw Error("unknown sampling \"" + name + "\" (expected auto, buffers or images)");
}

const char* decision_name(Decision d) {
  return kDecisionNames[static_cast<int>(d)];
}

Decision parse_decision(const std::string& name) {
  const std::string want = squash(name);
  for (int k = 0; k < 5; ++k)
    if (kDecisionNames[k] == want) return static_cast<Decision>(k);
  if (want == "maxproperty") return Decision::MaxProperty;
  if (want == "expr") return Decision::Expression;
  throw Error("unknown decision function \"" + name +
              "\" (expected max, proportional, fixed, expr:EXPRESSION or ranges:TABLE)");
}

bool is_mpp(Fusion f) {
  return f == Fusion::PF_MPP || f == Fusion::PGF_MPP || f == Fusion::MF_MPP ||
         f == Fusion::SF_MPP || f == Fusion::CF_MPP;
}

unsigned decision_inputs(Fusion f) {
  switch (f) {
    case Fusion::PF_OPP:
    case Fusion::PF_MPP:
      return kDecisionP | kDecisionM;
    case Fusion::PGF_OPP:
    case Fusion::PGF_MPP:
      return kDecisionP | kDecisionG | kDecisionM;
    case Fusion::MF_OPP:
    case Fusion::MF_MPP:
    case Fusion::SF_MPP:
    case Fusion::CF_OPP:
    case Fusion::CF_MPP:
      return kDecisionP | kDecisionM | kDecisionA | kDecisionC;
    default:
      return 0;
  }
}

// Piecewise-linear between the points, constant beyond the ends.
std::array<float, 4> TransferFunction::eval(float v) const {
  if (points.empty()) return {0, 0, 0, 0};
  if (!(v > points.front().value)) return points.front().rgba;
  if (!(v < points.back().value)) return points.back().rgba;
  const auto hi = std::upper_bound(points.begin(), points.end(), v,
                                   [](float x, const Point& p) { return x < p.value; });
  const auto lo = hi - 1;
  const float t = (v - lo->value) / (hi->value - lo->value);
  std::array<float, 4> c{};
  for (int k = 0; k < 4; ++k) c[k] = lo->rgba[k] + t * (hi->rgba[k] - lo->rgba[k]);
  return c;
}

// Background and fat transparent (the paper drops fat too); the kidney's tissues coloured
// as in the demo's slices, the collecting system most opaque.
std::vector<Material> phantom_materials() {
  std::vector<Material> m(kPhantomTissues);
  m[Fat] = {{0.9f, 0.15f, 0.1f}, 0.0f};
  m[Cortex] = {{0.1f, 0.8f, 0.2f}, 0.08f};
  m[Medulla] = {{0.15f, 0.3f, 1.0f}, 0.15f};
  m[Collecting] = {{1, 1, 1}, 0.6f};
  return m;
}

std::vector<Material> phantom_surface_materials() {
  std::vector<Material> m = phantom_materials();
  m[Cortex].opacity = 0.3f;
  m[Medulla].opacity = 0.5f;
  m[Collecting].opacity = 0.9f;
  return m;
}

}  // namespace voxfuse
