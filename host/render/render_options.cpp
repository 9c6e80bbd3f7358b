// The fusion methods' table on the host (voxfuse::Fusion's rows, tied to
// kernels/common/fusion_table.h by static_asserts), names and parsing of fusion methods,
// decision functions and the other options, and 1D transfer-function evaluation.
#include <algorithm>
#include <cctype>
#include <string>
#include <vector>

#include "voxfuse/errors.hpp"
#include "voxfuse/render.hpp"

namespace voxfuse {
namespace {

// The table's rows, in id order.
constexpr FusionInfo kFusions[] = {
#define VF_FUSION_ROW(ID, Enum, name, objects, combine, key, reads, grads, study) \
  {Fusion::Enum, name, objects, combine, key, reads, grads, study != 0},
    VF_FUSION_TABLE(VF_FUSION_ROW)
#undef VF_FUSION_ROW
};
constexpr int kFusionCount = int(sizeof(kFusions) / sizeof(kFusions[0]));

// What the kernels and the code below rely on, row by row.
static_assert(kFusionCount == VF_FUSION_COUNT, "VF_FUSION_COUNT is the number of rows");
static_assert(VF_RD_P == kDecisionP && VF_RD_G == kDecisionG && VF_RD_M == kDecisionM &&
                  VF_RD_A == kDecisionA && VF_RD_C == kDecisionC,
              "VF_RD_* are the DecisionInputKind bits");
constexpr bool rows_consistent() {
  for (int i = 0; i < kFusionCount; ++i) {
    const FusionInfo& r = kFusions[i];
    if (int(r.fusion) != i) return false;  // ids 0..count-1 in row order: kFusions[id]
    const bool decides = r.combine != VF_FC_NONE;
    if (decides != (r.key != VF_FK_NONE) || decides != (r.reads != 0)) return false;
    if (r.reads & ~unsigned(kDecisionAll)) return false;
    // The kernels take ids 0..VF_FUSION_CLASS as the first paper's volume modes.
    const bool volume_materials = r.objects == VF_FO_MATERIALS && r.fusion != Fusion::Iso;
    if (volume_materials != (i <= VF_FUSION_CLASS)) return false;
    if (r.objects == VF_FO_MATERIALS && decides) return false;  // materials take no decision
    if (r.study_tf && r.combine != VF_FC_MPP) return false;     // only a mix needs a new TF
  }
  return true;
}
static_assert(rows_consistent(), "a row of kernels/common/fusion_table.h breaks its rules");

constexpr const char* kDecisionNames[] = {"max", "proportional", "fixed", "expression", "ranges"};

// Lower case without '-', '_', '&' and spaces, so "P&GF-OPP", "pgf_opp" and "PGFOPP" agree.
std::string squash(const std::string& s) {
  std::string out;
  for (unsigned char c : s)
    if (c != '-' && c != '_' && c != '&' && c != ' ') out += char(std::tolower(c));
  return out;
}

}  // namespace

const FusionInfo& fusion_info(Fusion f) {
  const int i = static_cast<int>(f);
  if (i < 0 || i >= kFusionCount)
    throw Error("render: fusion id " + std::to_string(i) + " is no method");
  return kFusions[i];
}

const char* fusion_name(Fusion f) {
  return fusion_info(f).name;
}

std::string fusion_names(int objects) {
  std::vector<const char*> names;
  for (const FusionInfo& r : kFusions)
    if (objects < 0 || r.objects == objects) names.push_back(r.name);
  std::string out;
  for (size_t i = 0; i < names.size(); ++i)
    out += (i == 0 ? "" : i + 1 == names.size() ? " or " : ", ") + std::string(names[i]);
  return out;
}

Fusion parse_fusion(const std::string& name) {
  const std::string want = squash(name);
  for (const FusionInfo& r : kFusions)
    if (squash(r.name) == want) return r.fusion;
  if (want == "composedgradient" || want == "gradientopacity") return Fusion::GradientOpacity;
  if (want == "classdecision") return Fusion::ClassDecision;
  if (want == "isosurface" || want == "surface" || want == "surfaces") return Fusion::Iso;
  throw Error("unknown fusion mode \"" + name + "\" (expected " + fusion_names() + ")");
}

bool is_material_mode(Fusion f) {
  return fusion_info(f).objects == VF_FO_MATERIALS;
}

bool is_mpp(Fusion f) {
  return fusion_info(f).combine == VF_FC_MPP;
}

unsigned decision_inputs(Fusion f) {
  return fusion_info(f).reads;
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

}  // namespace voxfuse
