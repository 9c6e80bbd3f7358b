// Kernel builds: every program voxfuse builds, with the options it builds it with, compiles
// without a warning in the compiler's build log. The programs come from the code paths that
// build them (the ray caster's setups, the EM and marching-cubes constructors), on a device
// with no voxfuse disk cache and an empty PoCL cache, so that every build really compiles.
#include <gtest/gtest.h>

#include <cstdlib>
#include <random>
#include <string>
#include <vector>

#include "classify/em_internal.hpp"
#include "decision_eval_source.hpp"
#include "render/raycast/raycast_setup.hpp"
#include "render_test_util.hpp"
#include "roofline.hpp"
#include "test_util.hpp"
#include "voxfuse/classify.hpp"
#include "voxfuse/decision.hpp"
#include "voxfuse/device.hpp"
#include "voxfuse/program_cache.hpp"
#include "voxfuse/render.hpp"
#include "voxfuse/slices.hpp"
#include "voxfuse/study.hpp"
#include "voxfuse/surfaces.hpp"

using namespace voxfuse;

namespace {

// The device, opened once per process with both program caches out of the way: voxfuse's
// disk cache off, PoCL's in a fresh folder (it is read when the platform first loads).
std::shared_ptr<Device> fresh_device() {
  static std::shared_ptr<Device> d = [] {
    const std::string pocl = test::scratch_dir() + "/pocl-cache";
    setenv("POCL_CACHE_DIR", pocl.c_str(), 1);
    setenv("VOXFUSE_CACHE_DIR", "-", 1);
    return Device::open();
  }();
  return d;
}

// Checks the programs compiled since the first `from` builds: at least one, none with a
// warning. Returns how many there are now.
size_t expect_clean_builds(Device& d, size_t from) {
  const std::vector<ProgramBuild> b = d.programs().builds();
  EXPECT_GT(b.size(), from) << "nothing was compiled (a cache answered?)";
  for (size_t i = from; i < b.size(); ++i)
    EXPECT_EQ(b[i].log.find("warning:"), std::string::npos)
        << "kernels/" << b[i].name << " built with " << b[i].options << ":\n"
        << b[i].log;
  return b.size();
}

// Builds what VolumeRenderer::render would for settings st over `properties` volumes: the
// one-ray kernel (from buffers, and with `images` from 3D images where the pipeline may
// sample them) and the 8- and 16-ray packet kernels where the pipeline takes packets.
void build_render_programs(Device& d, const Grid& g, int properties, RenderSettings st,
                           bool images = true) {
  render_detail::Setup s = render_detail::make_setup(g, properties, st);
  render_detail::raycast_kernel(d, s);
  if (images && s.params.fusion != VF_FUSION_ISO && !s.otf) {
    render_detail::Setup sampled = s;
    sampled.options += " -D VF_IMAGES=1";
    render_detail::raycast_kernel(d, sampled);
  }
  for (int packet : {8, 16}) {
    st.packet = packet;
    const int rays = render_detail::packet_rays(s, st, d.info(), false, size_t(g.voxels()));
    if (rays) render_detail::packet_kernel(d, s, rays);
  }
}

TransferFunction ramp(float r, float gr, float b) {
  return {{{0.1f, {0, 0, 0, 0}}, {0.6f, {r, gr, b, 0.4f}}, {1.0f, {1, 1, 1, 0.8f}}}};
}

// The small view over three channels, each through its own ramp.
RenderSettings channel_view() {
  RenderSettings st = test::small_view();
  st.tfs = {ramp(1, 0.3f, 0.3f), ramp(0.3f, 1, 0.3f), ramp(0.3f, 0.3f, 1)};
  st.study_tf = ramp(1, 1, 0.5f);
  return st;
}

// A study of n channels of uniform noise on a small grid, for the EM programs.
Study small_study(int n) {
  const Grid g = test::grid_of({12, 10, 9}, {1.0, 1.1, 1.4});
  std::mt19937 rng(3);
  std::uniform_real_distribution<float> u(0, 1);
  std::vector<Volume> vols;
  std::vector<std::string> names;
  for (int c = 0; c < n; ++c) {
    std::vector<float> v(g.voxels());
    for (auto& x : v) x = u(rng) + float(c);
    vols.push_back(Volume::from_float(g, v));
    names.push_back("c" + std::to_string(c));
  }
  return make_study(std::move(vols), names);
}

// A decision expression over the richest inputs the method reads (opacities, else gradient
// magnitudes, else the values).
std::string expression(unsigned reads, bool mpp) {
  if (reads & kDecisionA)
    return mpp ? "a1, 0.5 * a2, p3 > 0.5 ? a3 : 0" : "a3 > 0.1 ? 3 : (a1 >= a2 ? 1 : 2)";
  if (reads & kDecisionG)
    return mpp ? "g1, 0.5 * g2, p3 > 0.5 ? g3 : 0" : "g1 > 0.1 && p1 > 0.5 ? 1 : (g3 > g2 ? 3 : 2)";
  return mpp ? "p1, 0.5 * p2, p3 > 0.5 ? p3 : 0" : "p3 > 0.5 && p1 < 0.4 ? 3 : 1";
}

// Range tables of two intervals for one rule, OPP and MPP.
const char* kRangesOpp =
    R"({"ranges": [{"when": {"p3": [0.5, null], "p1": [null, 0.4]}, "select": 3}],
        "default": 1})";
const char* kRangesMpp =
    R"({"ranges": [{"when": {"p3": [0.5, null], "p1": [null, 0.4]}, "weights": [1, 0, 2]}],
        "default": [1, 1, 1]})";

}  // namespace

// The fixed programs: slice colouring, the roofline probes, marching cubes (flying-edges
// rows, row scan) and the ray caster's gradient precomputation.
TEST(KernelBuild, FixedProgramsHaveNoWarnings) {
  auto d = fresh_device();
  const size_t from = d->programs().builds().size();
  const Grid g = test::grid_of({8, 8, 8}, {1, 1, 1});
  SliceRenderer slices(d, g, std::vector<float>(512, 0.5f), 1);
  RooflineProbes roofline(d);
  MarchingCubes mc(d);
  d->kernel("raycast_prep.cl", "raycast_sobel");
  expect_clean_builds(*d, from);
}

// The EM programs: em_estep plain (diagonal and full covariances, two and five classes) and
// under each weighting and neighbourhood (6, 18, 26, with and without the voxel itself), and
// em_labels, for one channel and three.
TEST(KernelBuild, ClassificationProgramsHaveNoWarnings) {
  auto d = fresh_device();
  size_t from = d->programs().builds().size();
  for (int n : {1, 3}) {
    std::vector<std::string> warn;
    const Study st = small_study(n);
    const em::Data data = em::prepare(st, &warn);
    for (Covariance cov : {Covariance::Diagonal, Covariance::Full})
      for (int K : {2, 5}) {
        em::DeviceEm em(*d, data, K, cov, NeighbourhoodOptions{Weighting::None});
        from = expect_clean_builds(*d, from);
      }
    for (Weighting w : {Weighting::Paper, Weighting::Prior, Weighting::Potts})
      for (int conn : {6, 18, 26})
        for (bool self : {false, true}) {
          NeighbourhoodOptions nb;
          nb.weighting = w;
          nb.connectivity = conn;
          nb.include_self = self;
          em::DeviceEm em(*d, data, 3, Covariance::Diagonal, nb);
          from = expect_clean_builds(*d, from);
        }
  }
}

// The ray caster on tissue probabilities: composed, gradient opacity, class decision and
// iso surfaces under every shading model, with point lights, attenuation, depth cueing,
// per-material surfaces, the gradient methods and gradients on the fly.
TEST(KernelBuild, MaterialRenderProgramsHaveNoWarnings) {
  auto d = fresh_device();
  size_t from = d->programs().builds().size();
  const test::Blobs b = test::blob_scene(3);
  RenderSettings base = test::small_view();
  base.materials = {{{1, 0.2f, 0.2f}, 0.6f}, {{0.2f, 1, 0.2f}, 0.4f}, {{0.2f, 0.2f, 1}, 0.5f}};
  for (Fusion f : {Fusion::Composed, Fusion::GradientOpacity, Fusion::ClassDecision, Fusion::Iso})
    for (ShadingModel m : {ShadingModel::Phong, ShadingModel::EmissionAbsorption,
                           ShadingModel::EmissionOnly, ShadingModel::Hybrid}) {
      if (f == Fusion::Iso && (m == ShadingModel::EmissionOnly || m == ShadingModel::Hybrid))
        continue;
      RenderSettings st = base;
      st.fusion = f;
      st.model = m;
      build_render_programs(*d, b.grid, 3, st, m == ShadingModel::Phong);
      from = expect_clean_builds(*d, from);
    }
  RenderSettings st = base;
  st.lights = {Light{}, Light{}};
  st.lights[1].point = true;
  st.attenuation = {1, 0.01f, 0.001f};
  st.depth_cue = 0.5f;
  st.surfaces = {{0.2f, 0.7f, 0.3f, 12}, {0.3f, 0.6f, 0.2f, 30}, {0.25f, 0.75f, 0.25f, 24}};
  build_render_programs(*d, b.grid, 3, st, false);
  from = expect_clean_builds(*d, from);
  for (GradientMethod gm :
       {GradientMethod::Central, GradientMethod::Forward, GradientMethod::Backward})
    for (bool otf : {false, true}) {
      st = base;
      st.gradient = gm;
      st.gradient_on_the_fly = otf;
      build_render_programs(*d, b.grid, 3, st, false);
      from = expect_clean_builds(*d, from);
    }
  st = base;
  st.gradient_on_the_fly = true;
  build_render_programs(*d, b.grid, 3, st);
  expect_clean_builds(*d, from);
}

// The ray caster on channels: every fusion method under the max decision, shaded (from
// buffers and images) and not, over one channel and three, and with the gradient of the norm.
TEST(KernelBuild, ChannelRenderProgramsHaveNoWarnings) {
  auto d = fresh_device();
  size_t from = d->programs().builds().size();
  const test::Blobs b = test::blob_scene(3);
  const test::Blobs one = test::blob_scene(1);
  const RenderSettings base = channel_view();
  for (int f = int(Fusion::PF_OPP); f <= int(Fusion::CF_MPP); ++f) {
    RenderSettings st = base;
    st.fusion = Fusion(f);
    for (bool shading : {true, false}) {
      st.shading = shading;
      build_render_programs(*d, b.grid, 3, st, shading);
      from = expect_clean_builds(*d, from);
    }
    st = base;
    st.fusion = Fusion(f);
    st.tfs = {base.tfs[0]};
    build_render_programs(*d, one.grid, 1, st);
    from = expect_clean_builds(*d, from);
    st = base;
    st.fusion = Fusion(f);
    st.decision = Decision::Fixed;
    st.gradient_of_norm = true;
    build_render_programs(*d, b.grid, 3, st, false);
    from = expect_clean_builds(*d, from);
  }
}

// The other decisions of every fusion method: proportional, fixed, an expression and a range
// table (both compiled into the kernel); and the decision tests' evaluation kernel.
TEST(KernelBuild, DecisionRenderProgramsHaveNoWarnings) {
  auto d = fresh_device();
  size_t from = d->programs().builds().size();
  const test::Blobs b = test::blob_scene(3);
  for (int f = int(Fusion::PF_OPP); f <= int(Fusion::CF_MPP); ++f) {
    const Fusion fusion = Fusion(f);
    const bool mpp = is_mpp(fusion);
    const unsigned reads = decision_inputs(fusion);
    for (Decision dec :
         {Decision::Proportional, Decision::Fixed, Decision::Expression, Decision::Ranges}) {
      RenderSettings st = channel_view();
      st.fusion = fusion;
      st.decision = dec;
      if (dec == Decision::Fixed && mpp) st.weights = {0.5f, 0.3f, 0.2f};
      if (dec == Decision::Expression)
        st.expression = parse_decision_expression(expression(reads, mpp), 3, mpp, reads);
      if (dec == Decision::Ranges)
        st.ranges = parse_range_table(mpp ? kRangesMpp : kRangesOpp, 3, mpp, reads, "test");
      build_render_programs(*d, b.grid, 3, st, false);
      from = expect_clean_builds(*d, from);
    }
  }
  // tests/kernels/decision_eval.cl, through which the decision tests run the emitted code.
  for (bool mpp : {false, true}) {
    const DecisionExpr e = parse_decision_expression(expression(kDecisionAll, mpp), 3, mpp);
    d->programs().get_source("decision_eval.cl",
                             emit_decision_opencl(e) + test::decision_eval_source(), "-D VF_N=3");
  }
  expect_clean_builds(*d, from);
}

// An id that is no row of common/fusion_table.h, or one the packet kernel does not serve,
// or no decision, stops the build at the kernel's #error instead of rendering another
// method or decision.
TEST(KernelBuild, UnknownFusionIdIsABuildError) {
  Device& d = *fresh_device();
  auto build_log = [&](const char* file, const char* kernel, const std::string& options) {
    try {
      d.kernel(file, kernel, options);
    } catch (const BuildError& e) {
      return e.log();
    }
    return std::string("(built)");
  };
  const std::string rest = " -D VF_NPROPS=1 -D VF_NGRAD=0 -D VF_DECISION=0 -D VF_SHADING=0";
  const std::vector<std::string> unknown = {"", " -D VF_FUSION=-1",
                                            " -D VF_FUSION=" + std::to_string(VF_FUSION_COUNT)};
  for (const std::string& fusion : unknown) {
    const std::string log = build_log("raycast.cl", "raycast_render", fusion + rest);
    EXPECT_NE(log.find("VF_FUSION: not the id of a row"), std::string::npos)
        << fusion << ": " << log;
  }
  const std::string packet = "-D VF_PACKET=16 -D VF_SHADING=0 -D VF_NPROPS=3 -D VF_FUSION=";
  // CF-OPP is MF-OPP's pipeline there (the host builds that one), and ids of no row.
  for (int id : {int(VF_FUSION_CF_OPP), -1, int(VF_FUSION_COUNT)}) {
    const std::string log =
        build_log("raycast_packet.cl", "raycast_packet", packet + std::to_string(id));
    EXPECT_NE(log.find("the packet kernel serves"), std::string::npos) << id << ": " << log;
  }
  // An MPP method's expression decision without its generated source, a decision that is
  // none.
  const std::string expr_log = build_log("raycast_packet.cl", "raycast_packet",
                                         packet + std::to_string(VF_FUSION_MF_MPP) +
                                             " -D VF_DECISION=" + std::to_string(VF_DECISION_EXPR));
  EXPECT_NE(expr_log.find("an expression decision without its generated"), std::string::npos)
      << expr_log;
  const std::string none_log =
      build_log("raycast_packet.cl", "raycast_packet",
                packet + std::to_string(VF_FUSION_MF_MPP) + " -D VF_DECISION=5");
  EXPECT_NE(none_log.find("VF_DECISION: not a decision id"), std::string::npos) << none_log;
  // A decision id that is none, or an expression decision without its generated source.
  for (const char* decision : {" -D VF_DECISION=5", " -D VF_DECISION=-1"}) {
    const std::string log = build_log(
        "raycast.cl", "raycast_render",
        std::string(" -D VF_FUSION=3 -D VF_NPROPS=1 -D VF_NGRAD=0 -D VF_SHADING=0") + decision);
    EXPECT_NE(log.find("VF_DECISION: not a decision id"), std::string::npos) << decision << log;
  }
  EXPECT_NE(build_log("raycast.cl", "raycast_render",
                      " -D VF_FUSION=3 -D VF_NPROPS=1 -D VF_NGRAD=0 -D VF_SHADING=0 -D "
                      "VF_DECISION=3")
                .find("an expression decision without"),
            std::string::npos);
  // The same options with a row's id build.
  EXPECT_EQ(build_log("raycast.cl", "raycast_render", " -D VF_FUSION=3" + rest), "(built)");
  for (int f : {VF_FUSION_MF_OPP, VF_FUSION_PF_MPP, VF_FUSION_PGF_OPP, VF_FUSION_PGF_MPP,
                VF_FUSION_MF_MPP, VF_FUSION_SF_MPP, VF_FUSION_CF_MPP})
    EXPECT_EQ(build_log("raycast_packet.cl", "raycast_packet", packet + std::to_string(f)),
              "(built)")
        << f;
}
