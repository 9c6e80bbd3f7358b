// The bias field inside EM (kernels/em_bias.cl): its kernels against the scalar reference,
// recovery of a known field, BIC's decision under --bias auto, channels that take none, and
// the command line.
#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <nlohmann/json.hpp>
#include <random>

#include "classify/em_internal.hpp"
#include "test_util.hpp"
#include "voxfuse/classify.hpp"
#include "voxfuse/errors.hpp"
#include "voxfuse/io.hpp"

using namespace voxfuse;

namespace {

// Declared tolerances: float kernels against the reference (which shares common/em_bias.h's
// monomials; the kernel evaluates the field row by row by Horner's rule instead).
constexpr test::Tolerance kLogLik{1e-2, 2e-6};
constexpr test::Tolerance kPosterior{2e-4, 0};
constexpr test::Tolerance kBlockSum{2e-3, 2e-4};  // g and h summed over up to 512 voxels

std::shared_ptr<Device> device() {
  static std::shared_ptr<Device> d = Device::open();
  return d;
}

// Four tissues (a ball, two half-spaces and the rest) in n channels of positive means, with
// Gaussian noise, multiplied by field(x, y, z) (x, y, z in [-1, 1] over the grid). truth gets
// the tissue per voxel (1..4).
template <class Field>
Study tissues(int n, double noise, Field field, std::vector<uint8_t>* truth = nullptr,
              std::array<int64_t, 3> dims = {40, 36, 30}) {
  Grid g;
  g.dims = dims;
  g.spacing = {1.0, 1.0, 1.5};
  g.affine = affine_from_spacing(g.spacing);
  std::mt19937_64 rng(7);
  std::normal_distribution<double> noise_d(0, noise);
  const double means[4][3] = {{30, 110, 60}, {60, 50, 90}, {90, 90, 40}, {120, 70, 120}};
  std::vector<std::vector<float>> ch(n, std::vector<float>(g.voxels()));
  if (truth) truth->assign(g.voxels(), 0);
  for (int64_t z = 0; z < dims[2]; ++z)
    for (int64_t y = 0; y < dims[1]; ++y)
      for (int64_t x = 0; x < dims[0]; ++x) {
        const double u = 2.0 * x / (dims[0] - 1) - 1, v = 2.0 * y / (dims[1] - 1) - 1,
                     w = 2.0 * z / (dims[2] - 1) - 1;
        int k = 0;
        if (u * u + v * v + w * w < 0.2)
          k = 3;
        else if (u < -0.2)
          k = 1;
        else if (v > 0.2)
          k = 2;
        if (truth) (*truth)[g.index(x, y, z)] = static_cast<uint8_t>(k + 1);
        const double f = field(u, v, w);
        for (int c = 0; c < n; ++c)
          ch[c][g.index(x, y, z)] = float(f * (means[k][c] + noise_d(rng)));
      }
  std::vector<Volume> vols;
  for (int c = 0; c < n; ++c) vols.push_back(Volume::from_float(g, ch[c]));
  return make_study(std::move(vols), {});
}

double flat(double, double, double) {
  return 1.0;
}
// A smooth field of order 2 spanning about 0.55 to 1.45.
double strong(double u, double v, double w) {
  return std::exp(0.3 * u - 0.2 * v * v + 0.15 * u * w);
}

struct Run {
  int status = -1;
  std::string err;
};
// `voxfuse ARGS` in dir, its exit status and stderr.
Run cli(const std::string& dir, const std::string& args) {
  const std::string e = dir + "/stderr.txt";
  const int w = std::system(
      ("cd '" + dir + "' && " + VOXFUSE_CLI + " " + args + " > /dev/null 2> " + e).c_str());
  Run r;
  r.status = WIFEXITED(w) ? WEXITSTATUS(w) : -1;
  std::ifstream in(e);
  r.err.assign(std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>());
  return r;
}

double agreement(const std::vector<uint8_t>& labels, const std::vector<uint8_t>& truth) {
  int64_t same = 0;
  for (size_t i = 0; i < truth.size(); ++i) same += labels[i] == truth[i];
  return double(same) / double(truth.size());
}

}  // namespace

// em_bias_apply and em_bias_terms against reference_bias_apply / reference_bias_terms.
TEST(BiasKernels, ApplyAndTermsMatchReference) {
  for (Covariance cov : {Covariance::Diagonal, Covariance::Full}) {
    const Study st = tissues(3, 6.0, flat);
    const em::Data d = em::prepare(st, nullptr);
    const int K = 4;
    ClassifyOptions o;
    o.covariance = cov;
    const em::Model m = em::initialise(d, K, o, nullptr);
    NeighbourhoodOptions none;
    none.weighting = Weighting::None;
    em::DeviceEm dev(*device(), d, K, cov, none);
    em::BiasField f = em::bias_field(d, 3, em::bias_channels(d));
    ASSERT_EQ(f.channels.size(), 3u);
    ASSERT_EQ(f.params.terms, 19);
    for (int c = 0; c < 3; ++c)
      for (int t = 0; t < f.params.terms; ++t)
        f.params.coef[c * VF_BIAS_MAX_TERMS + t] = 0.04f * float((t + c) % 5 - 2);
    dev.apply_bias(f);
    const em::Data corrected = em::reference_bias_apply(d, f);
    std::vector<double> ref(d.box_voxels() * K, 0.0);
    const double ll = em::reference_estep(corrected, m, cov, none, false, {}, &ref);
    // The E-step reads the corrected channels: same likelihood and posteriors as the
    // reference's corrected data, and unlike the uncorrected data's.
    const double uncorrected = em::reference_estep(d, m, cov, none, false, {}, nullptr);
    const double device_ll = dev.estep(m, false);
    EXPECT_TRUE(kLogLik.ok(device_ll, ll)) << device_ll << " vs " << ll;
    EXPECT_FALSE(kLogLik.ok(device_ll, uncorrected)) << "the field changed nothing";
    std::vector<float> post;
    std::vector<uint8_t> labels;
    dev.results(&post, &labels);
    for (int64_t v = 0; v < d.voxels; ++v)
      for (int k = 0; k < K; ++k)
        ASSERT_TRUE(kPosterior.ok(post[v * K + k], ref[d.box_index[v] * K + k])) << v;
    const std::vector<double> a = dev.bias_terms(m, f);
    const std::vector<double> b = em::reference_bias_terms(corrected, m, cov, ref, f);
    ASSERT_EQ(a.size(), b.size());
    int nonzero = 0;
    for (size_t i = 0; i < a.size(); ++i) {
      ASSERT_TRUE(kBlockSum.ok(a[i], b[i])) << "block sum " << i << ": " << a[i] << " vs " << b[i];
      nonzero += b[i] != 0;
    }
    EXPECT_GT(nonzero, int(a.size()) / 2);
  }
}

// The centred monomials average to 0 over the mask (so the field's Jacobian is 0), and a
// step from block sums moves the coefficients only of the channels with a field.
TEST(BiasField, CentredBasisAndStepOnlyOnItsChannels) {
  const Study st = tissues(2, 6.0, strong);
  const em::Data d = em::prepare(st, nullptr);
  em::BiasField f = em::bias_field(d, 2, {1});
  std::vector<double> mean(f.params.terms, 0.0);
  float phi[VF_BIAS_MAX_TERMS];
  for (int64_t v = 0; v < d.voxels; ++v) {
    const int64_t i = d.box_index[v], X = d.box_dims[0], Y = d.box_dims[1];
    vf_bias_monomials(&f.params, float(i % X), float((i / X) % Y), float(i / (X * Y)), phi);
    for (int t = 0; t < f.params.terms; ++t) mean[t] += phi[t] / double(d.voxels);
  }
  for (int t = 0; t < f.params.terms; ++t) EXPECT_NEAR(mean[t], 0.0, 1e-4) << "term " << t;
  // The multiplier's range (row by row, Horner) against every voxel's monomials.
  {
    em::BiasField g = f;
    for (int t = 0; t < g.params.terms; ++t) g.params.coef[VF_BIAS_MAX_TERMS + t] = 0.05f * (t % 3);
    double lo = INFINITY, hi = -INFINITY;
    for (int64_t v = 0; v < d.voxels; ++v) {
      const int64_t i = d.box_index[v], X = d.box_dims[0], Y = d.box_dims[1];
      const double m = em::bias_multiplier(g, 1, i % X, (i / X) % Y, i / (X * Y));
      lo = std::min(lo, m), hi = std::max(hi, m);
    }
    const auto [rlo, rhi] = em::bias_range(g, d, 1);
    EXPECT_NEAR(rlo, lo, 1e-5);
    EXPECT_NEAR(rhi, hi, 1e-5);
    EXPECT_LT(lo, 0.99);
    EXPECT_GT(hi, 1.01);
  }
  ClassifyOptions o;
  const em::Model m = em::initialise(d, 3, o, nullptr);
  em::DeviceEm dev(*device(), d, 3, Covariance::Diagonal, NeighbourhoodOptions{});
  dev.estep(m, false);
  EXPECT_GT(em::bias_step(&f, dev.bias_terms(m, f), d.n), 0.0);
  for (int t = 0; t < f.params.terms; ++t) {
    EXPECT_EQ(f.params.coef[0 * VF_BIAS_MAX_TERMS + t], 0.0f);
    EXPECT_TRUE(std::isfinite(f.params.coef[1 * VF_BIAS_MAX_TERMS + t]));
  }
}

// A shared field steps once on the channels' summed gradients and curvatures and gives every
// channel the same coefficients; on two copies of one channel that is each copy's own step.
TEST(BiasField, SharedStepIsThePerChannelStepOnCopies) {
  Study st = tissues(2, 6.0, strong);
  st.channels[1] = st.channels[0];
  const em::Data d = em::prepare(st, nullptr);
  em::BiasField each = em::bias_field(d, 2, {0, 1}), shared = each;
  shared.shared = true;
  ClassifyOptions o;
  const em::Model m = em::initialise(d, 3, o, nullptr);
  em::DeviceEm dev(*device(), d, 3, Covariance::Diagonal, NeighbourhoodOptions{});
  dev.estep(m, false);
  const std::vector<double> terms = dev.bias_terms(m, each);
  EXPECT_GT(em::bias_step(&each, terms, d.n), 0.0);
  EXPECT_GT(em::bias_step(&shared, terms, d.n), 0.0);
  for (int t = 0; t < each.params.terms; ++t) {
    const float a = each.params.coef[t], b = shared.params.coef[t];
    EXPECT_EQ(shared.params.coef[VF_BIAS_MAX_TERMS + t], b) << "term " << t;
    EXPECT_NEAR(b, a, 1e-5 + 1e-4 * std::fabs(a)) << "term " << t;
    EXPECT_NEAR(each.params.coef[VF_BIAS_MAX_TERMS + t], a, 1e-5 + 1e-4 * std::fabs(a));
  }
}

// A strong smooth field: without correction the tissues bleed into each other; with the
// field fitted in EM the labels come back, and the correction undoes the field up to a
// constant factor.
TEST(BiasField, RecoversAKnownField) {
  std::vector<uint8_t> truth;
  const Study st = tissues(3, 4.0, strong, &truth);
  ClassifyOptions o;
  o.classes = 4;
  o.bias = BiasMode::Off;
  const Classification plain = classify(*device(), st, o);
  o.bias = BiasMode::On;
  o.corrected_channels = true;
  const Classification fitted = classify(*device(), st, o);
  const double a0 = agreement(plain.labels.bytes, truth),
               a1 = agreement(fitted.labels.bytes, truth);
  EXPECT_GT(a1, 0.99) << "with the field (plain: " << a0 << ")";
  EXPECT_GT(a1, a0 + 0.02) << "the field should matter here";
  ASSERT_TRUE(fitted.bias.kept);
  ASSERT_EQ(fitted.corrected.size(), 3u);
  // log(corrected / input) + log(field) is one constant per channel.
  const Grid& g = st.grid;
  for (int c = 0; c < 3; ++c) {
    const std::vector<float> in = st.channels[c].to_float(), out = fitted.corrected[c].to_float();
    double s = 0, s2 = 0;
    int64_t count = 0;
    for (int64_t z = 0; z < g.dims[2]; ++z)
      for (int64_t y = 0; y < g.dims[1]; ++y)
        for (int64_t x = 0; x < g.dims[0]; ++x) {
          const int64_t i = g.index(x, y, z);
          const double r =
              std::log(out[i] / in[i]) +
              std::log(strong(2.0 * x / (g.dims[0] - 1) - 1, 2.0 * y / (g.dims[1] - 1) - 1,
                              2.0 * z / (g.dims[2] - 1) - 1));
          s += r, s2 += r * r, ++count;
        }
    const double sd = std::sqrt(std::max(0.0, s2 / count - (s / count) * (s / count)));
    EXPECT_LT(sd, 0.02) << "channel " << c;
  }
}

// The field goes on being fitted after its own stage (here with the partial-volume classes):
// the corrected channels and the reported coefficients are both the final field's, so each
// corrected voxel is its input times the multiplier the reported coefficients give.
TEST(BiasField, CorrectedChannelsAreTheReportedFinalField) {
  const Study st = tissues(2, 4.0, strong);
  ClassifyOptions o;
  o.classes = 3;
  o.bias = BiasMode::On;
  o.partial_volume = PartialVolumeMode::On;
  o.corrected_channels = true;
  const Classification c = classify(*device(), st, o);
  ASSERT_TRUE(c.bias.kept);
  ASSERT_EQ(c.corrected.size(), 2u);
  const em::Data d = em::prepare(st, nullptr);
  em::BiasField field = em::bias_field(d, o.bias_order, c.bias.channels);
  ASSERT_EQ(c.bias.coefficients.size(), c.bias.channels.size());
  for (size_t i = 0; i < c.bias.channels.size(); ++i)
    for (int t = 0; t < field.params.terms; ++t)
      field.params.coef[c.bias.channels[i] * VF_BIAS_MAX_TERMS + t] = c.bias.coefficients[i][t];
  const Grid& g = st.grid;
  double worst = 0;
  for (int ch : c.bias.channels) {
    const std::vector<float> in = st.channels[ch].to_float(), out = c.corrected[ch].to_float();
    for (int64_t z = 0; z < g.dims[2]; ++z)
      for (int64_t y = 0; y < g.dims[1]; ++y)
        for (int64_t x = 0; x < g.dims[0]; ++x) {
          // In the field's box coordinates, held at its value on the mask's bounding box
          // outside it, as the outputs are.
          const int64_t p[3] = {x, y, z};
          double q[3];
          for (int a = 0; a < 3; ++a) {
            const double lo = field.params.origin[a], hi = field.params.inv_half[a] > 0
                                                               ? lo + 2.0 / field.params.inv_half[a]
                                                               : lo;
            q[a] = std::clamp(double(p[a] - d.box_origin[a]), lo, hi);
          }
          const int64_t i = g.index(x, y, z);
          const double want = in[i] * em::bias_multiplier(field, ch, q[0], q[1], q[2]);
          worst = std::max(worst, std::fabs(out[i] - want) / std::max(1e-6, std::fabs(want)));
        }
  }
  EXPECT_LT(worst, 1e-5) << "corrected channels from another field than the reported one";
}

// --bias auto keeps a field that pays for its coefficients and drops one that does not.
TEST(BiasField, AutoKeepsItOnlyWhereItPays) {
  ClassifyOptions o;
  o.classes = 4;
  o.bias = BiasMode::Auto;
  const Classification with = classify(*device(), tissues(2, 4.0, strong), o);
  EXPECT_TRUE(with.bias.kept) << with.bias.gain << " vs " << with.bias.penalty;
  const Classification without = classify(*device(), tissues(2, 4.0, flat), o);
  EXPECT_FALSE(without.bias.kept) << without.bias.gain << " vs " << without.bias.penalty;
  EXPECT_GT(without.bias.penalty, 0.0);
  // Dropped: the result is the fit without a field.
  ClassifyOptions off = o;
  off.bias = BiasMode::Off;
  const Classification plain = classify(*device(), tissues(2, 4.0, flat), off);
  EXPECT_GT(agreement(without.labels.bytes, plain.labels.bytes), 0.999);
}

// Channels with masked values below 0 (z-scores) take no field; with none left, a warning.
TEST(BiasField, ChannelsBelowZeroTakeNone) {
  const Study st = tissues(2, 4.0, flat);
  std::vector<float> shifted = st.channels[1].to_float();
  for (float& v : shifted) v -= 80.0f;
  std::vector<Volume> mixed = {st.channels[0], Volume::from_float(st.grid, shifted)};
  ClassifyOptions o;
  o.classes = 4;
  o.bias = BiasMode::On;
  const Classification c = classify(*device(), make_study(mixed, {}), o);
  EXPECT_EQ(c.bias.channels, std::vector<int>({0}));
  std::vector<float> first = st.channels[0].to_float();
  for (float& v : first) v -= 80.0f;
  const Classification none =
      classify(*device(), make_study({Volume::from_float(st.grid, first), mixed[1]}, {}), o);
  EXPECT_TRUE(none.bias.channels.empty());
  EXPECT_FALSE(none.bias.kept);
  bool warned = false;
  for (const auto& w : none.warnings) warned |= w.find("no channel takes one") != std::string::npos;
  EXPECT_TRUE(warned);
}

TEST(BiasCli, OptionsReportAndCorrectedChannels) {
  namespace fs = std::filesystem;
  const std::string dir = test::scratch_dir();
  const Study st = tissues(2, 4.0, strong);
  const std::string a = dir + "/a.nii.gz", b = dir + "/b.nii.gz";
  write_nifti(a, st.channels[0]);
  write_nifti(b, st.channels[1]);
  const auto bad = cli(dir, "classify " + a + " " + b + " --bias sometimes -o out");
  EXPECT_NE(bad.status, 0);
  EXPECT_NE(bad.err.find("--bias: \"sometimes\" (off, on or auto)"), std::string::npos) << bad.err;
  const auto order = cli(dir, "classify " + a + " --bias on --bias-order 7 -o out");
  EXPECT_NE(order.status, 0);
  EXPECT_NE(order.err.find("--bias-order"), std::string::npos) << order.err;
  const auto ok =
      cli(dir, "-q classify " + a + " " + b + " -k 4 --bias on --write-corrected -o out");
  ASSERT_EQ(ok.status, 0) << ok.err;
  nlohmann::json r;
  std::ifstream(dir + "/out/report.json") >> r;
  EXPECT_EQ(r["options"]["bias"], "on");
  EXPECT_EQ(r["options"]["bias_field"], "shared");
  EXPECT_TRUE(r["bias_field"]["kept"].get<bool>());
  EXPECT_TRUE(r["bias_field"]["shared"].get<bool>());
  ASSERT_EQ(r["bias_field"]["channels"].size(), 2u);
  EXPECT_EQ(r["bias_field"]["channels"][0]["coefficients"],
            r["bias_field"]["channels"][1]["coefficients"]);
  EXPECT_LT(r["bias_field"]["channels"][0]["multiplier_min"].get<double>(), 0.95);
  EXPECT_EQ(r["outputs"]["corrected"].size(), 2u);
  for (const char* f : {"corrected_1.nii.gz", "corrected_2.nii.gz"}) {
    ASSERT_TRUE(fs::exists(dir + "/out/" + f)) << f;
    const Volume v = read_volume(dir + "/out/" + f);
    EXPECT_EQ(v.grid.dims, st.grid.dims);
  }
  // One field per channel: each its own coefficients (the two channels' tissues differ).
  const auto each =
      cli(dir, "-q classify " + a + " " + b + " -k 4 --bias on --bias-field per-channel -o each");
  ASSERT_EQ(each.status, 0) << each.err;
  nlohmann::json e;
  std::ifstream(dir + "/each/report.json") >> e;
  EXPECT_EQ(e["options"]["bias_field"], "per-channel");
  EXPECT_FALSE(e["bias_field"]["shared"].get<bool>());
  EXPECT_NE(e["bias_field"]["channels"][0]["coefficients"],
            e["bias_field"]["channels"][1]["coefficients"]);
  const auto wrong = cli(dir, "classify " + a + " --bias on --bias-field both -o out");
  EXPECT_NE(wrong.status, 0);
  EXPECT_NE(wrong.err.find("--bias-field"), std::string::npos) << wrong.err;
  // A later run without a field removes the corrected channels it does not write.
  const auto again = cli(dir, "-q classify " + a + " " + b + " -k 4 -o out");
  ASSERT_EQ(again.status, 0) << again.err;
  EXPECT_FALSE(fs::exists(dir + "/out/corrected_1.nii.gz"));
}
