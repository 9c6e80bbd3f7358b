// The channel-subset ensemble (host/classify/em_ensemble.cpp). Marginal: the E-step of a model's
// marginal on a subset of the channels, embedded on all of them, equals the double reference on
// the subset alone (mixel and outlier classes included). Refit: the maps are the average of the
// single fits on the whole study and on each subset holding the best-separating channel (from
// the whole fit's class means). Both: the labels are the average's argmax, the quantised maps
// add up to the full scale; where the ensemble does not apply it leaves the one fit as it was.
#include <gtest/gtest.h>

#include <cmath>
#include <nlohmann/json.hpp>
#include <random>

#include "classify/em_internal.hpp"
#include "cli_test_util.hpp"
#include "test_util.hpp"
#include "voxfuse/classify.hpp"
#include "voxfuse/io.hpp"

using namespace voxfuse;

namespace {

// Declared tolerances: the float E-step kernel against the double reference (test_classify).
constexpr test::Tolerance kPosterior{2e-4, 0};
constexpr test::Tolerance kLogLik{1e-2, 2e-6};

std::shared_ptr<Device> device() {
  static std::shared_ptr<Device> d = Device::open();
  return d;
}

// Three slabs along x (classes 0, 1, 2), n channels whose class means differ (channel c puts
// the classes at 40 (k + 1) + 7 c ((k * (c + 1)) % 3)), Gaussian noise of sd `noise`.
Study slabs(int n, double noise) {
  Grid g;
  g.dims = {30, 16, 12};
  g.spacing = {1.0, 1.0, 1.0};
  g.affine = affine_from_spacing(g.spacing);
  std::mt19937_64 rng(3);
  std::normal_distribution<double> z(0, noise);
  std::vector<Volume> vols;
  std::vector<std::vector<float>> ch(n, std::vector<float>(g.voxels()));
  for (int64_t zv = 0; zv < g.dims[2]; ++zv)
    for (int64_t y = 0; y < g.dims[1]; ++y)
      for (int64_t x = 0; x < g.dims[0]; ++x) {
        const int k = int(x / 10);
        for (int c = 0; c < n; ++c)
          ch[c][g.index(x, y, zv)] = float(40.0 * (k + 1) + 7.0 * c * ((k * (c + 1)) % 3) + z(rng));
      }
  for (int c = 0; c < n; ++c) vols.push_back(Volume::from_float(g, ch[c]));
  return make_study(std::move(vols), {});
}

Study channels_of(const Study& st, const std::vector<int>& keep) {
  std::vector<Volume> vols;
  for (int c : keep) vols.push_back(st.channels[c]);
  return make_study(std::move(vols), {});
}

// b's maps with its classes renamed to a's by the most voxels labelled both (as the ensemble
// does; on these slabs the pairing is one to one).
std::vector<float> matched(const Classification& a, const Classification& b) {
  const int K = a.classes;
  const int64_t G = a.grid.voxels();
  std::vector<float> out(b.probabilities.size());
  for (int kb = 0; kb < K; ++kb) {
    int64_t most = -1;
    int ka = 0;
    for (int k = 0; k < K; ++k) {
      int64_t both = 0;
      for (int64_t i = 0; i < G; ++i)
        both += a.labels.bytes[i] == k + 1 && b.labels.bytes[i] == kb + 1;
      if (both > most) most = both, ka = k;
    }
    std::copy_n(b.probabilities.begin() + kb * G, G, out.begin() + ka * G);
  }
  return out;
}

// d restricted to the channels `keep`.
em::Data channels_of(const em::Data& d, const std::vector<int>& keep) {
  em::Data s = d;
  s.n = int(keep.size());
  s.x.clear();
  s.centre.clear();
  s.scale.clear();
  for (int64_t v = 0; v < d.voxels; ++v)
    for (int c : keep) s.x.push_back(d.x[v * d.n + c]);
  for (int c : keep) s.centre.push_back(d.centre[c]), s.scale.push_back(d.scale[c]);
  return s;
}

// The one fit (K = 3) of st and its ensemble in `mode`.
std::pair<Classification, Classification> one_and_ensemble(const Study& st, EnsembleMode mode) {
  ClassifyOptions o;
  o.classes = 3;
  o.ensemble = EnsembleMode::Off;
  Classification one = classify(*device(), st, o);
  o.ensemble = mode;
  return {std::move(one), classify(*device(), st, o)};
}

// Every voxel's probabilities of c add up to 1 and its label is their argmax.
void expect_sums_and_argmax(const Classification& c) {
  const int64_t G = c.grid.voxels();
  for (int64_t i = 0; i < G; ++i) {
    float sum = 0, best = -1;
    int label = 0;
    for (int k = 0; k < c.classes; ++k) {
      const float p = c.probabilities[k * G + i];
      sum += p;
      if (p > best) best = p, label = k + 1;
    }
    ASSERT_NEAR(sum, 1.0f, 1e-5f) << "voxel " << i;
    ASSERT_EQ(c.labels.bytes[i], label) << "voxel " << i;
  }
}

// The E-step of a marginal embedded on every channel (what the marginal ensemble runs) against
// the reference E-step of the marginal on the subset's channels alone: plain, then weighted;
// the model with mixel classes and an outlier class on the last channel, for every
// covariance form.
class MarginalEStep : public ::testing::TestWithParam<Covariance> {};

TEST_P(MarginalEStep, EqualsTheSubsetsReference) {
  const Covariance cov = GetParam();
  const Study st = slabs(3, 10.0);
  const em::Data d = em::prepare(st, nullptr);
  ClassifyOptions o;
  o.covariance = cov;
  em::Model m = em::initialise(d, 3, o, nullptr);
  m = em::with_mixes(m, em::neighbouring_pairs(m, cov), 0.1);
  m.mix_noise = em::noise_variance(d);
  em::set_mix_terms(&m, o.covariance_floor);
  m = em::with_outlier(m, 2, cov, o.outliers);
  ASSERT_EQ(m.K, 6);
  NeighbourhoodOptions nb;
  em::DeviceEm dev(*device(), d, m.K, cov, nb, m.outlier, int(m.mix.size()));
  for (const std::vector<int>& keep : {std::vector<int>{0, 2}, std::vector<int>{2}}) {
    const em::Model ms = em::marginal_model(m, keep, cov, o);
    ASSERT_EQ(ms.outlier, int(keep.size()) - 1);
    const std::vector<EmClass> cls = em::embed_classes(em::device_classes(ms, cov), keep);
    const em::Data ds = channels_of(d, keep);
    const int K = m.K;
    std::vector<double> ref1(ds.box_voxels() * K, 0.0), ref2(ds.box_voxels() * K, 0.0);
    const double ll1 = em::reference_estep(ds, ms, cov, nb, false, ref1, &ref1);
    EXPECT_TRUE(kLogLik.ok(dev.estep(cls, false), ll1)) << keep.size() << " channels";
    const double ll2 = em::reference_estep(ds, ms, cov, nb, true, ref1, &ref2);
    EXPECT_TRUE(kLogLik.ok(dev.estep(cls, true), ll2)) << keep.size() << " channels, weighted";
    std::vector<float> post;
    std::vector<uint8_t> labels;
    dev.results(&post, &labels);
    for (int64_t v = 0; v < d.voxels; ++v)
      for (int k = 0; k < K; ++k)
        ASSERT_TRUE(kPosterior.ok(post[v * K + k], ref2[d.box_index[v] * K + k]))
            << keep.size() << " channels, voxel " << v << " class " << k << ": device "
            << post[v * K + k] << " reference " << ref2[d.box_index[v] * K + k];
  }
}

INSTANTIATE_TEST_SUITE_P(AllCovariances, MarginalEStep,
                         ::testing::Values(Covariance::Full, Covariance::Diagonal,
                                           Covariance::Tied),
                         [](const auto& info) { return std::string(covariance_name(info.param)); });

// The marginal ensemble's maps are the one fit's averaged with each subset's: they differ from
// the one fit's, add up to 1 per voxel, and the labels are their argmax.
TEST(Ensemble, MarginalAveragesTheSubsets) {
  const auto [one, ens] = one_and_ensemble(slabs(3, 14.0), EnsembleMode::Marginal);
  ASSERT_EQ(ens.classes, 3);
  ASSERT_EQ(ens.ensemble.size(), 3u);
  for (const auto& m : ens.ensemble) {
    EXPECT_TRUE(m.used);
    EXPECT_NE(std::find(m.channels.begin(), m.channels.end(), one.init_channel), m.channels.end());
    EXPECT_GE(m.iterations, 1);
    EXPECT_LE(m.iterations, em::kMarginalIterations);
  }
  expect_sums_and_argmax(ens);
  double moved = 0;
  for (size_t i = 0; i < ens.probabilities.size(); ++i)
    moved = std::max(moved, double(std::abs(ens.probabilities[i] - one.probabilities[i])));
  EXPECT_GT(moved, 0.01);
  // The model and the starts stay the one fit's.
  EXPECT_EQ(ens.iterations, one.iterations);
  EXPECT_EQ(ens.model[0].mean, one.model[0].mean);
}

TEST(Ensemble, AveragesTheSubsetFits) {
  const Study st = slabs(2, 14.0);
  const auto [one, ens] = one_and_ensemble(st, EnsembleMode::Refit);
  ASSERT_EQ(ens.classes, 3);
  ASSERT_GE(one.init_channel, 0);
  // Two channels: one subset besides the whole study, the best-separating channel alone.
  ASSERT_EQ(ens.ensemble.size(), 1u);
  EXPECT_TRUE(ens.ensemble[0].used);
  ASSERT_EQ(ens.ensemble[0].channels, std::vector<int>{one.init_channel});
  // The subset's fit starts from the whole fit's class means on its channel.
  ClassifyOptions single;
  single.classes = 3;
  for (const auto& m : one.model) single.init_means.push_back({m.mean[one.init_channel]});
  const Classification alone = classify(*device(), channels_of(st, {one.init_channel}), single);
  const std::vector<float> other = matched(one, alone);
  const int64_t G = st.grid.voxels();
  const test::Tolerance kAverage{1e-6, 1e-6};
  expect_sums_and_argmax(ens);
  int64_t differs = 0;
  for (int64_t i = 0; i < G; ++i) {
    for (int k = 0; k < 3; ++k)
      EXPECT_TRUE(kAverage.ok(ens.probabilities[k * G + i],
                              0.5 * (one.probabilities[k * G + i] + other[k * G + i])))
          << "voxel " << i << " class " << k;
    differs += ens.labels.bytes[i] != one.labels.bytes[i];
  }
  // The noise leaves the two fits' labels apart somewhere, so the average is not either one.
  EXPECT_GT(differs, 0);
  EXPECT_GT(ens.seconds.at("ensemble"), 0.0);
}

TEST(Ensemble, QuantisedMapsAddUpToTheFullScale) {
  const Study st = slabs(3, 10.0);
  for (EnsembleMode mode : {EnsembleMode::Marginal, EnsembleMode::Refit}) {
    ClassifyOptions o;
    o.classes = 3;
    o.ensemble = mode;
    o.storage = ProbabilityType::U8;
    const Classification c = classify(*device(), st, o);
    // Three channels: the best one with none, either or both of the other two, less the whole.
    ASSERT_EQ(c.ensemble.size(), 3u) << ensemble_name(mode);
    const int64_t G = st.grid.voxels();
    for (int64_t i = 0; i < G; ++i) {
      int sum = 0;
      for (int k = 0; k < 3; ++k) sum += c.quantised[k * G + i];
      ASSERT_EQ(sum, 255) << ensemble_name(mode) << ", voxel " << i;
    }
  }
}

TEST(Ensemble, MoreThanFourChannelsKeepTheOneFit) {
  const Study st = slabs(5, 10.0);
  ClassifyOptions o;
  o.classes = 3;
  o.ensemble = EnsembleMode::Off;
  const Classification one = classify(*device(), st, o);
  for (EnsembleMode mode : {EnsembleMode::Marginal, EnsembleMode::Refit}) {
    o.ensemble = mode;
    const Classification c = classify(*device(), st, o);
    EXPECT_TRUE(c.ensemble.empty());
    ASSERT_FALSE(c.warnings.empty());
    EXPECT_NE(c.warnings.back().find("at most 4 channels"), std::string::npos) << c.warnings.back();
    EXPECT_EQ(c.probabilities, one.probabilities);
  }
}

// --ensemble on the command line: the default is marginal, each mode is named in the report
// with its subsets, and an unknown mode is a one-line error that writes nothing.
TEST(EnsembleCli, ModesReportAndErrors) {
  const std::string dir = test::scratch_dir();
  const Study st = slabs(3, 10.0);
  std::string inputs;
  for (int c = 0; c < 3; ++c) {
    const std::string f = dir + "/c" + std::to_string(c) + ".nii.gz";
    write_nifti(f, st.channels[c]);
    inputs += " " + f;
  }
  for (const std::string mode : {"", "marginal", "refit", "off"}) {
    const std::string out = dir + "/out_" + (mode.empty() ? "default" : mode);
    const auto r =
        test::run_cli(dir, "-q classify" + inputs + " -k 3" +
                               (mode.empty() ? "" : " --ensemble " + mode) + " -o " + out);
    ASSERT_EQ(r.status, 0) << r.err;
    const auto report = nlohmann::json::parse(test::slurp(out + "/report.json"));
    EXPECT_EQ(report["options"]["ensemble"], mode.empty() ? "marginal" : mode);
    EXPECT_EQ(report.contains("ensemble") ? report["ensemble"].size() : 0u, mode == "off" ? 0u : 3u)
        << mode;
  }
  const auto bad = test::run_cli(dir, "classify" + inputs + " --ensemble on -o bad");
  EXPECT_EQ(bad.code, 1);
  EXPECT_NE(bad.err.find("--ensemble: \"on\" (off, marginal or refit)"), std::string::npos)
      << bad.err;
  EXPECT_FALSE(std::filesystem::exists(dir + "/bad"));
}

}  // namespace
