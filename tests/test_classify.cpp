// Classification: the EM kernels against their double reference, recovery of a synthetic
// mixture, stability where the model degenerates, determinism and quantisation.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <nlohmann/json.hpp>
#include <random>

#include "classify/em_internal.hpp"
#include "classify_test_util.hpp"
#include "core/test_hooks.hpp"
#include "test_util.hpp"
#include "voxfuse/classify.hpp"
#include "voxfuse/degrade.hpp"
#include "voxfuse/errors.hpp"
#include "voxfuse/io.hpp"

using namespace voxfuse;

namespace {

// Declared tolerances: float kernels against the double reference.
constexpr test::Tolerance kPosterior{2e-4, 0};  // per posterior
constexpr test::Tolerance kStats{1e-2, 2e-5};   // sums over ~5000 voxels
constexpr test::Tolerance kLogLik{1e-2, 2e-6};

std::shared_ptr<Device> device() {
  static std::shared_ptr<Device> d = Device::open();
  return d;
}

// Three blobs (spheres) in a background class, n channels, Gaussian noise: a spatially
// structured mixture with known means.
Study blobs(int n, double noise, uint64_t seed, std::array<int64_t, 3> dims = {24, 20, 18}) {
  Grid g;
  g.dims = dims;
  g.spacing = {1.0, 1.2, 2.0};
  g.affine = affine_from_spacing(g.spacing);
  std::mt19937_64 rng(seed);
  std::normal_distribution<double> noise_d(0, noise);
  const double means[4][3] = {{10, 80, 30}, {40, 20, 60}, {70, 60, 10}, {100, 40, 90}};
  std::vector<std::vector<float>> ch(n, std::vector<float>(g.voxels()));
  for (int64_t z = 0; z < dims[2]; ++z)
    for (int64_t y = 0; y < dims[1]; ++y)
      for (int64_t x = 0; x < dims[0]; ++x) {
        int k = 0;
        const double cx = x - dims[0] / 2.0, cy = y - dims[1] / 2.0, cz = z - dims[2] / 2.0;
        if (cx * cx + cy * cy + cz * cz < 30)
          k = 3;
        else if (cx < -3)
          k = 1;
        else if (cy > 3)
          k = 2;
        for (int c = 0; c < n; ++c) ch[c][g.index(x, y, z)] = float(means[k][c] + noise_d(rng));
      }
  std::vector<Volume> vols;
  for (int c = 0; c < n; ++c) vols.push_back(Volume::from_float(g, ch[c]));
  return make_study(std::move(vols), {});
}

em::Model start_model(const em::Data& d, int K, Covariance cov) {
  ClassifyOptions o;
  o.covariance = cov;
  return em::initialise(d, K, o, nullptr);
}

// Device posteriors (voxels x K) against the reference's (K per box voxel).
void expect_posteriors(const em::Data& d, int K, const std::vector<float>& post,
                       const std::vector<double>& ref) {
  for (int64_t v = 0; v < d.voxels; ++v)
    for (int k = 0; k < K; ++k)
      ASSERT_TRUE(kPosterior.ok(post[v * K + k], ref[d.box_index[v] * K + k]))
          << "voxel " << d.grid_index[v] << " class " << k << ": device " << post[v * K + k]
          << " reference " << ref[d.box_index[v] * K + k];
}

}  // namespace

// The E-step and statistics kernels equal the double reference for every weighting.
class EmKernels : public ::testing::TestWithParam<std::tuple<int, Covariance, Weighting>> {};

TEST_P(EmKernels, MatchReference) {
  const auto [n, cov, weighting] = GetParam();
  const Study st = blobs(n, 8.0, 3);
  const em::Data d = em::prepare(st, nullptr);
  const int K = 4;
  const em::Model m = start_model(d, K, cov);
  NeighbourhoodOptions nb;
  nb.weighting = weighting;
  nb.strength = weighting == Weighting::Prior ? 0.6 : 1.5;
  em::DeviceEm dev(*device(), d, K, cov, nb);
  // Step 1 (plain) gives the previous posteriors; step 2 uses the neighbourhood.
  std::vector<double> ref1(d.box_voxels() * K, 0.0), ref2(d.box_voxels() * K, 0.0);
  const double ll1 = em::reference_estep(d, m, cov, nb, false, ref1, &ref1);
  EXPECT_TRUE(kLogLik.ok(dev.estep(m, false), ll1));
  const double ll2 = em::reference_estep(d, m, cov, nb, true, ref1, &ref2);
  EXPECT_TRUE(kLogLik.ok(dev.estep(m, true), ll2)) << "weighted log-likelihood";
  std::vector<float> post;
  std::vector<uint8_t> labels;
  dev.results(&post, &labels);
  expect_posteriors(d, K, post, ref2);
  // em_labels: 1 + argmax of the reference posteriors, wherever the top two are not a tie
  // within the posterior tolerance.
  for (int64_t v = 0; v < d.voxels; ++v) {
    const double* r = &ref2[d.box_index[v] * K];
    int best = 0, second = -1;
    for (int k = 1; k < K; ++k) {
      if (r[k] > r[best]) {
        second = best;
        best = k;
      } else if (second < 0 || r[k] > r[second]) {
        second = k;
      }
    }
    if (second >= 0 && r[best] - r[second] > 2 * kPosterior.abs) {
      ASSERT_EQ(labels[v], best + 1) << "voxel " << d.grid_index[v];
    }
  }
  const em::Stats a = dev.statistics(), b = em::reference_stats(d, K, ref2);
  for (int k = 0; k < K; ++k) {
    ASSERT_TRUE(kStats.ok(a.r[k], b.r[k])) << "sum r, class " << k;
    for (int c = 0; c < n; ++c) ASSERT_TRUE(kStats.ok(a.rx[k * n + c], b.rx[k * n + c]));
    for (int r = 0; r < n; ++r) {
      ASSERT_TRUE(kStats.ok(a.rxx[(k * n + r) * n + r], b.rxx[(k * n + r) * n + r]));
      if (cov == Covariance::Diagonal) continue;
      for (int c = 0; c < n; ++c) {
        ASSERT_TRUE(kStats.ok(a.rxx[(k * n + r) * n + c], b.rxx[(k * n + r) * n + c]));
      }
    }
  }
}

INSTANTIATE_TEST_SUITE_P(
    AllVariants, EmKernels,
    ::testing::Combine(::testing::Values(1, 3),
                       ::testing::Values(Covariance::Full, Covariance::Diagonal, Covariance::Tied),
                       ::testing::Values(Weighting::None, Weighting::Paper, Weighting::Prior,
                                         Weighting::Potts)));

// The weighted E-step equals the reference for every stencil (the kernel reads it by neighbour
// row: 6 / 18 / 26 neighbours, with or without the voxel itself, equal or distance weights),
// on a box whose rows hold several vectors, and for the prior at full strength (s = 1, where
// the mixing prior of a class can fall to its floor).
class EmStencil : public ::testing::TestWithParam<std::tuple<int, bool, bool, Weighting>> {};

TEST_P(EmStencil, MatchesReference) {
  const auto [connectivity, self, distance, weighting] = GetParam();
  const Study st = blobs(1, 8.0, 4, {40, 12, 10});
  const em::Data d = em::prepare(st, nullptr);
  const int K = 3;
  const em::Model m = start_model(d, K, Covariance::Diagonal);
  NeighbourhoodOptions nb;
  nb.weighting = weighting;
  nb.strength = 1.0;
  nb.connectivity = connectivity;
  nb.include_self = self;
  nb.distance_weighted = distance;
  em::DeviceEm dev(*device(), d, K, Covariance::Diagonal, nb);
  std::vector<double> ref1(d.box_voxels() * K, 0.0), ref2(d.box_voxels() * K, 0.0);
  em::reference_estep(d, m, Covariance::Diagonal, nb, false, ref1, &ref1);
  dev.estep(m, false);
  const double ll2 = em::reference_estep(d, m, Covariance::Diagonal, nb, true, ref1, &ref2);
  EXPECT_TRUE(kLogLik.ok(dev.estep(m, true), ll2)) << "weighted log-likelihood";
  std::vector<float> post;
  std::vector<uint8_t> labels;
  dev.results(&post, &labels);
  expect_posteriors(d, K, post, ref2);
}

INSTANTIATE_TEST_SUITE_P(AllStencils, EmStencil,
                         ::testing::Combine(::testing::Values(6, 18, 26), ::testing::Bool(),
                                            ::testing::Bool(),
                                            ::testing::Values(Weighting::Prior, Weighting::Paper)));

TEST(Classify, RecoversSyntheticMixture) {
  const Study st = blobs(3, 6.0, 5, {32, 28, 24});
  ClassifyOptions o;
  o.classes = 4;
  o.covariance = Covariance::Full;
  const Classification c = classify(*device(), st, o);
  ASSERT_EQ(c.classes, 4);
  // Ordered by the first channel's mean: 10, 40, 70, 100.
  const double want[4][3] = {{10, 80, 30}, {40, 20, 60}, {70, 60, 10}, {100, 40, 90}};
  for (int k = 0; k < 4; ++k) {
    for (int a = 0; a < 3; ++a) EXPECT_NEAR(c.model[k].mean[a], want[k][a], 1.0) << k << "," << a;
    for (int a = 0; a < 3; ++a) EXPECT_NEAR(std::sqrt(c.model[k].covariance[a * 3 + a]), 6.0, 0.8);
    EXPECT_NEAR(c.model[k].covariance[0 * 3 + 1], 0.0, 6.0) << "channels independent";
  }
  EXPECT_TRUE(c.converged);
}

TEST(Classify, SameSeedSameLabels) {
  const Study st = blobs(2, 12.0, 9);
  ClassifyOptions o;
  o.classes = 4;
  const Classification a = classify(*device(), st, o), b = classify(*device(), st, o);
  EXPECT_EQ(a.labels.bytes, b.labels.bytes);
  EXPECT_EQ(a.probabilities, b.probabilities);
}

TEST(Classify, ProbabilitiesSumToOneAndQuantiseExactly) {
  const Study st = blobs(2, 15.0, 2);
  for (ProbabilityType t : {ProbabilityType::U8, ProbabilityType::U16}) {
    ClassifyOptions o;
    o.classes = 3;
    o.storage = t;
    const Classification c = classify(*device(), st, o);
    const int64_t G = c.grid.voxels();
    const int full = t == ProbabilityType::U8 ? 255 : 65535;
    for (int64_t i = 0; i < G; ++i) {
      double s = 0;
      int q = 0;
      for (int k = 0; k < c.classes; ++k)
        s += c.probabilities[k * G + i], q += c.quantised[k * G + i];
      ASSERT_NEAR(s, 1.0, 1e-5) << "voxel " << i;
      ASSERT_EQ(q, full) << "voxel " << i;
    }
  }
}

// --- Stability where the model degenerates: never a NaN, a clear message where it stops ---

void expect_finite(const Classification& c) {
  for (float p : c.probabilities) ASSERT_TRUE(std::isfinite(p));
  for (const auto& m : c.model) {
    for (double v : m.mean) ASSERT_TRUE(std::isfinite(v));
    for (double v : m.covariance) ASSERT_TRUE(std::isfinite(v));
  }
  for (double ll : c.log_likelihood) ASSERT_TRUE(std::isfinite(ll));
}

TEST(Stability, TwoIdenticalChannels) {
  Study st = blobs(1, 5.0, 1);
  st.channels.push_back(st.channels[0]);
  st.names.push_back("copy");
  ClassifyOptions o;
  o.classes = 4;
  o.covariance = Covariance::Full;  // singular without the floor
  const Classification c = classify(*device(), st, o);
  expect_finite(c);
  EXPECT_EQ(c.classes, 4);
}

TEST(Stability, ConstantVolume) {
  Grid g;
  g.dims = {10, 10, 10};
  const Study st = make_study({Volume::from_float(g, std::vector<float>(1000, 7.0f))}, {});
  ClassifyOptions o;
  o.classes = 3;
  const Classification c = classify(*device(), st, o);
  expect_finite(c);
  EXPECT_FALSE(c.warnings.empty()) << "a constant channel is reported";
}

TEST(Stability, MoreClassesThanDistinctValues) {
  Grid g;
  g.dims = {12, 12, 12};
  std::vector<float> v(g.voxels());
  for (int64_t i = 0; i < g.voxels(); ++i) v[i] = (i % 7 < 3) ? 1.0f : 2.0f;
  ClassifyOptions o;
  o.classes = 5;
  const Classification c = classify(*device(), make_study({Volume::from_float(g, v)}, {}), o);
  expect_finite(c);
}

TEST(Stability, NonFiniteVoxelsAreExcludedAndCounted) {
  Study st = blobs(2, 5.0, 4);
  auto f = st.channels[1].to_float();
  f[5] = NAN;
  f[77] = INFINITY;
  f[300] = -INFINITY;
  st.channels[1] = Volume::from_float(st.grid, f);
  ClassifyOptions o;
  o.classes = 4;
  const Classification c = classify(*device(), st, o);
  expect_finite(c);
  EXPECT_EQ(c.excluded_nonfinite, 3);
  EXPECT_EQ(c.labels.bytes[77], 0) << "excluded voxels get no label";
}

TEST(Stability, EmptyMaskIsAClearError) {
  Study st = blobs(1, 5.0, 4);
  st.mask =
      Volume::from_float_as(st.grid, std::vector<float>(st.grid.voxels(), 0.0f), DataType::U8);
  try {
    classify(*device(), st, ClassifyOptions{});
    FAIL() << "expected Error";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("mask"), std::string::npos) << e.what();
  }
}

TEST(Stability, OneClass) {
  const Study st = blobs(2, 5.0, 4);
  ClassifyOptions o;
  o.classes = 1;
  const Classification c = classify(*device(), st, o);
  expect_finite(c);
  for (int64_t i = 0; i < c.grid.voxels(); ++i) ASSERT_FLOAT_EQ(c.probabilities[i], 1.0f);
}

TEST(Stability, BadOptionsAreClearErrors) {
  const Study st = blobs(1, 5.0, 4);
  ClassifyOptions o;
  o.classes = 17;
  EXPECT_THROW(classify(*device(), st, o), Error);
  o.classes = 3;
  o.neighbourhood.connectivity = 7;
  EXPECT_THROW(classify(*device(), st, o), Error);
  o.neighbourhood.connectivity = 6;
  o.neighbourhood.strength = 1.5;  // the mixing prior mixes with a weight in [0, 1]
  EXPECT_THROW(classify(*device(), st, o), Error);
  o.neighbourhood.strength = 0.5;
  o.init_means = {{1.0}, {2.0}};
  EXPECT_THROW(classify(*device(), st, o), Error) << "two means for three classes";
}

TEST(Classify, AutoChoosesTheBlobCount) {
  const Study st = blobs(2, 5.0, 8, {28, 24, 20});
  ClassifyOptions o;
  o.classes = 0;
  o.auto_min = 2;
  o.auto_max = 6;
  const Classification c = classify(*device(), st, o);
  EXPECT_EQ(c.classes, 4);
  ASSERT_EQ(c.bic.size(), 5u);
  ASSERT_EQ(c.icl.size(), 5u);
  int smallest = 0;
  for (size_t i = 0; i < c.icl.size(); ++i) {
    EXPECT_EQ(c.icl[i].first, c.bic[i].first);
    EXPECT_GE(c.icl[i].second, c.bic[i].second) << "ICL adds an entropy, which is >= 0";
    if (c.icl[i].second < c.icl[smallest].second) smallest = int(i);
  }
  EXPECT_EQ(c.icl[smallest].first, 4) << "the smallest ICL picks K";
  const auto j = nlohmann::json::parse(classification_report(c));
  ASSERT_EQ(j["auto_classes"].size(), 5u);
  EXPECT_TRUE(j["auto_classes"][2]["chosen"].get<bool>());
  EXPECT_DOUBLE_EQ(j["auto_classes"][2]["icl"].get<double>(), c.icl[2].second);
}

// The starts: by default (Init::Best) the k-means++ start and one start per channel, in
// order of decreasing 1D entropy, each run through the full EM; the highest final
// log-likelihood is chosen (the best-separating channel's within a margin) and reported.
// Init::Channel takes only the channel whose 1D mixture separates the classes best: here channel 2,
// as channel 1 is noise without classes.
// Two channels: pure noise (50 +- 20), then the blobs.
Study noise_and_blobs() {
  Study st = blobs(2, 5.0, 8);
  std::mt19937_64 rng(3);
  std::normal_distribution<double> noise(50, 20);
  std::vector<float> flat(st.grid.voxels());
  for (float& v : flat) v = float(noise(rng));
  st.channels[0] = Volume::from_float(st.grid, flat);
  return st;
}

// A bias step is Gauss-Newton, not an exact M-step: on a channel of pure noise with a class
// spread over two blobs, steps lowered the log-likelihood until a class variance overflowed
// (a non-finite log-likelihood at iteration 18). Such a step is taken back: the fit ends
// finite and, within EM's tolerance, no less likely than the one without a field.
TEST(Classify, BiasStepsThatLowerTheLikelihoodAreTakenBack) {
  const Study st = noise_and_blobs();
  ClassifyOptions o;
  o.classes = 3;
  o.partial_volume = PartialVolumeMode::Off;
  o.bias = BiasMode::Off;
  const Classification plain = classify(*device(), st, o);
  o.bias = BiasMode::On;
  std::vector<double> ll;
  o.on_iteration = [&](int, double v) { ll.push_back(v); };
  const Classification c = classify(*device(), st, o);
  ASSERT_TRUE(c.bias.kept);
  ASSERT_FALSE(ll.empty());
  for (double v : ll) ASSERT_TRUE(std::isfinite(v));
  EXPECT_GE(c.log_likelihood.back(),
            plain.log_likelihood.back() - 1e-4 * std::fabs(plain.log_likelihood.back()));
  std::vector<int64_t> count(4, 0);
  for (uint8_t l : c.labels.bytes) ++count[l < 4 ? l : 0];
  for (int k = 1; k <= 3; ++k) EXPECT_GT(count[k], 0) << "class " << k;
}

// Three classes without mixels and a bias field: the outputs are the chosen start's fit.
ClassifyOptions starts_only() {
  ClassifyOptions o;
  o.classes = 3;
  o.partial_volume = PartialVolumeMode::Off;
  o.bias = BiasMode::Off;
  return o;
}

// The best-separating channel's start runs first; a start that comes within reach of its fit
// stops there (it could only end at the same fit) and is never the one chosen.
TEST(Classify, AStartThatReachesTheFirstFitStopsThere) {
  Study st = noise_and_blobs();
  st.channels.push_back(st.channels[1]);  // its start is the same as the last channel's
  st.names.push_back("copy");
  const Classification c = classify(*device(), st, starts_only());
  ASSERT_EQ(c.starts.size(), 4u);
  const auto& last = c.starts.back();
  EXPECT_FALSE(last.joined);
  for (const auto& s : c.starts) EXPECT_FALSE(s.joined && s.chosen) << s.name;
  // The copy's start and the last channel's are the same model: its EM retraces the last
  // start's and stops on reaching that fit, before the iteration at which it converged.
  ASSERT_TRUE(last.channel == 1 || last.channel == 2);
  const auto& twin = c.starts[2].channel == 3 - last.channel ? c.starts[2] : c.starts[1];
  ASSERT_EQ(twin.channel, 3 - last.channel);
  EXPECT_TRUE(twin.joined);
  EXPECT_LT(twin.iterations, last.iterations);
  const auto j = nlohmann::json::parse(classification_report(c));
  EXPECT_FALSE(j["starts"][3]["joined"].get<bool>());
}

TEST(Classify, StartsAreFittedAndTheLikeliestWins) {
  const Study st = noise_and_blobs();
  ClassifyOptions o = starts_only();
  const Classification c = classify(*device(), st, o);
  ASSERT_EQ(c.starts.size(), 3u);
  EXPECT_EQ(c.starts[0].name, "k-means++");
  EXPECT_EQ(c.starts[1].channel, 0);
  EXPECT_EQ(c.starts[2].channel, 1);
  EXPECT_GT(c.starts[1].entropy, c.starts[2].entropy) << "the separating channel last";
  int chosen = -1;
  for (size_t i = 0; i < c.starts.size(); ++i)
    if (c.starts[i].chosen) {
      EXPECT_EQ(chosen, -1) << "one start chosen";
      chosen = int(i);
    }
  ASSERT_GE(chosen, 0);
  // The likeliest fit, or the best-separating channel's (the last start) when no other is
  // likelier by more than 0.05 nats per voxel.
  const double margin = chosen == 2 ? 0.05 * double(c.masked_voxels) : 0.0;
  for (const auto& s : c.starts)
    EXPECT_LE(s.log_likelihood, c.starts[chosen].log_likelihood + margin);
  // The chosen fit is then refined to the tolerance from its model (a plain E-step first).
  EXPECT_NEAR(c.log_likelihood.back(), c.starts[chosen].log_likelihood,
              1e-3 * std::fabs(c.starts[chosen].log_likelihood))
      << "the outputs are the chosen fit's";
  const auto j = nlohmann::json::parse(classification_report(c));
  ASSERT_EQ(j["starts"].size(), 3u);
  EXPECT_EQ(j["starts"][2]["channel"].get<int>(), 2) << "1-based in the report";
  EXPECT_EQ(j["options"]["init"], "best");

  o.init = Init::Channel;
  const Classification one = classify(*device(), st, o);
  ASSERT_EQ(one.starts.size(), 1u);
  EXPECT_EQ(one.init_channel, 1);
  o.init_channel = 0;
  EXPECT_EQ(classify(*device(), st, o).init_channel, 0) << "a given channel is taken";
  o.init_channel = 2;
  EXPECT_THROW(classify(*device(), st, o), Error) << "no third channel";
  o.init_channel = -1;
  o.init = Init::KMeans;
  const Classification km = classify(*device(), st, o);
  ASSERT_EQ(km.starts.size(), 1u);
  EXPECT_EQ(km.init_channel, -1);
}

// --covariance auto: diagonal, tied and full are scored at K and the smallest ICL is used
// and reported.
TEST(Classify, CovarianceAutoTakesTheSmallestIcl) {
  const Study st = blobs(3, 8.0, 7);
  ClassifyOptions o;
  o.classes = 4;
  o.covariance_auto = true;
  const Classification c = classify(*device(), st, o);
  ASSERT_EQ(c.covariance_candidates.size(), 3u);
  auto best = c.covariance_candidates[0];
  for (const auto& cc : c.covariance_candidates) {
    EXPECT_GE(cc.icl, cc.bic);
    if (cc.icl < best.icl) best = cc;
  }
  EXPECT_EQ(c.options.covariance, best.covariance);
  const auto j = nlohmann::json::parse(classification_report(c));
  ASSERT_EQ(j["auto_covariance"].size(), 3u);
  EXPECT_EQ(j["options"]["covariance"], covariance_name(best.covariance));
  int chosen = 0;
  for (const auto& a : j["auto_covariance"]) chosen += a["chosen"].get<bool>();
  EXPECT_EQ(chosen, 1);
}

// Tied covariance: the M-step gives every class the pooled within-class covariance
// sum_k sum_i r_ik (x_i - mu_k)(x_i - mu_k)^T / N plus the floor, computed here from the
// posteriors directly; the E-step kernels then see the same factor for every class.
TEST(Classify, TiedCovarianceIsThePooledWithinClassCovariance) {
  const Study st = blobs(3, 8.0, 6);
  const em::Data d = em::prepare(st, nullptr);
  const int K = 4, n = d.n;
  const em::Model start = start_model(d, K, Covariance::Full);
  std::vector<double> post(d.box_voxels() * K, 0.0);
  NeighbourhoodOptions none;
  none.weighting = Weighting::None;
  em::reference_estep(d, start, Covariance::Full, none, false, {}, &post);
  const double floor = 1e-3;
  const em::Model m =
      em::mstep(em::reference_stats(d, K, post), start, Covariance::Tied, floor, nullptr, nullptr);
  ASSERT_EQ(m.K, K);
  std::vector<double> pooled(n * n, 0.0);
  double total = 0;
  for (int64_t v = 0; v < d.voxels; ++v)
    for (int k = 0; k < K; ++k) {
      const double r = post[d.box_index[v] * K + k];
      total += r;
      for (int a = 0; a < n; ++a)
        for (int b = 0; b < n; ++b)
          pooled[a * n + b] +=
              r * (d.x[v * n + a] - m.mean[k][a]) * (d.x[v * n + b] - m.mean[k][b]);
    }
  for (int k = 0; k < K; ++k)
    for (int a = 0; a < n; ++a)
      for (int b = 0; b < n; ++b)
        EXPECT_NEAR(m.cov[k][a * n + b], pooled[a * n + b] / total + (a == b ? floor : 0.0), 1e-9)
            << "class " << k << " (" << a << ", " << b << ")";
  ClassifyOptions o;
  o.classes = K;
  o.covariance = Covariance::Tied;
  const Classification c = classify(*device(), st, o);
  for (int k = 1; k < c.classes; ++k)
    for (int i = 0; i < n * n; ++i)
      EXPECT_DOUBLE_EQ(c.model[k].covariance[i], c.model[0].covariance[i]);
  EXPECT_EQ(nlohmann::json::parse(classification_report(c))["options"]["covariance"], "tied");
}

TEST(Classify, WritesMapsLabelsPictureAndReport) {
  const Study st = blobs(2, 5.0, 8);
  ClassifyOptions o;
  o.classes = 4;
  o.storage = ProbabilityType::U8;
  const Classification c = classify(*device(), st, o);
  const auto files = write_classification(*device(), c, test::scratch_dir());
  ASSERT_EQ(files.size(), 4u + 3u);
  const Volume p1 = read_nifti(files[0]);
  EXPECT_EQ(p1.type, DataType::U8);
  EXPECT_NEAR(p1.scl_slope, 1.0 / 255, 1e-9) << "stored so readers see probabilities";
  const Volume lab = read_nifti(files[4]);
  EXPECT_EQ(lab.bytes, c.labels.bytes);
  const std::string report = classification_report(c);
  EXPECT_NE(report.find("\"log_likelihood\""), std::string::npos);
}

// Real data: the ICBM152 averages against its own tissue probability maps (fuzzy truth).
TEST(RealData, Icbm152AgreesWithItsTissueMaps) {
  VOXFUSE_REQUIRE_DATA("icbm152_avg152");
  const std::string base = data_root + "/icbm152_avg152/";
  Study st = load_study({base + "canonical/avg152T1.nii", base + "canonical/avg152T2.nii",
                         base + "canonical/avg152PD.nii"});
  const Volume csf = read_nifti(base + "toolbox_FieldMap/csf.nii");
  const Volume gm = read_nifti(base + "toolbox_FieldMap/grey.nii");
  const Volume wm = read_nifti(base + "toolbox_FieldMap/white.nii");
  // Mask: where the priors say brain tissue is likely; truth: their argmax.
  std::vector<float> mask(st.grid.voxels()), truth(st.grid.voxels());
  for (int64_t i = 0; i < st.grid.voxels(); ++i) {
    const float p[3] = {csf.value(i), gm.value(i), wm.value(i)};
    mask[i] = p[0] + p[1] + p[2] > 0.5f;
    truth[i] = mask[i] ? 1 + int(std::max_element(p, p + 3) - p) : 0;
  }
  st.mask = Volume::from_float_as(st.grid, mask, DataType::U8);
  ClassifyOptions o;
  o.classes = 3;
  const Classification c = classify(*device(), st, o);
  const Volume t = Volume::from_float_as(st.grid, truth, DataType::U8);
  // Regression floors below the figures measured when this test was written (CSF 0.26,
  // GM 0.75, WM 0.83): the avg152 images are 2 mm averages that are not skull-stripped, and
  // their priors are smooth maps, so CSF agrees poorly; bench_classify reports the figures.
  const double floor[3] = {0.2, 0.7, 0.78};
  for (int k = 1; k <= 3; ++k) {
    const double d = dice(c.labels, t, k);
    std::printf("icbm152 class %d dice %.3f\n", k, d);
    EXPECT_GT(d, floor[k - 1]) << "class " << k;
  }
}

// SRI24 with noise 9 % and bias 30 % (degrade(), the formulas of bench/peers/common.py): three
// channels must hold at least as well as T1 alone. The likeliest 3-class mixture of the noisy
// three channels spends a class on the mask's dark edge (mean Dice 0.54 from k-means++
// starts); the first-channel start keeps the tissues (0.83 against T1 alone's 0.77 when this
// test was written).
TEST(RealData, NoisySri24ThreeChannelsHoldAgainstT1Alone) {
  VOXFUSE_REQUIRE_DATA("sri24");
  Volume truth;
  const Study three = test::sri24_with_mask(data_root, &truth);
  Degradation g;
  g.noise_pct = 9;
  g.bias_pct = 30;
  g.seed = 1;
  const Study noisy = degrade(three, g);
  Study t1 = noisy;
  t1.channels.resize(1);
  ClassifyOptions o;
  o.classes = 3;
  auto mean_dice = [&](const Study& s, const char* name) {
    const Classification c = classify(*device(), s, o);
    double sum = 0;
    for (int k = 1; k <= 3; ++k) sum += dice(c.labels, truth, k);
    std::printf("sri24 noise 9%% bias 30%%, %s: mean dice %.3f\n", name, sum / 3);
    return sum / 3;
  };
  const double d3 = mean_dice(noisy, "T1+PD+T2"), d1 = mean_dice(t1, "T1");
  EXPECT_GT(d3, 0.78);
  EXPECT_GE(d3, d1);
}

// The command line end to end on a small phantom: outputs written, bad options refused with a
// non-zero exit and nothing written.
TEST(ClassifyCli, WritesOutputsAndRefusesBadOptions) {
  const std::string dir = test::scratch_dir(), cli = VOXFUSE_CLI;
  ASSERT_EQ(
      std::system((cli + " phantom -q --dims 40 36 48 -o " + dir + "/ph > /dev/null").c_str()), 0);
  const std::string ph = dir + "/ph/";
  const std::string inputs = ph + "unenhanced.nii.gz " + ph + "nephrographic.nii.gz " + ph +
                             "excretory.nii.gz --mask " + ph + "mask.nii.gz";
  ASSERT_EQ(std::system((cli + " classify -q " + inputs + " --classes 4 --prob-type u16 -o " + dir +
                         "/out > /dev/null")
                            .c_str()),
            0);
  for (const char* f :
       {"prob_1.nii.gz", "prob_4.nii.gz", "labels.nii.gz", "classes.png", "report.json"})
    EXPECT_TRUE(std::filesystem::exists(dir + "/out/" + f)) << f;
  EXPECT_EQ(read_nifti(dir + "/out/prob_2.nii.gz").type, DataType::U16);
  // A smaller, single-start initialisation: taken, and recorded in the report.
  ASSERT_EQ(std::system((cli + " classify -q " + inputs +
                         " --classes 4 --init-subsample 3000 --init-restarts 1 --init kmeans "
                         "--covariance tied -o " +
                         dir + "/small > /dev/null")
                            .c_str()),
            0);
  {
    std::ifstream in(dir + "/small/report.json");
    const auto j = nlohmann::json::parse(in);
    EXPECT_EQ(j["options"]["init_subsample"].get<int64_t>(), 3000);
    EXPECT_EQ(j["options"]["init_restarts"].get<int>(), 1);
    EXPECT_EQ(j["options"]["init"], "kmeans");
    EXPECT_EQ(j["options"]["covariance"], "tied");
  }
  for (const char* bad :
       {"--init-subsample 10", "--init-restarts 0", "--init likeliest", "--covariance spherical"})
    EXPECT_NE(std::system(
                  (cli + " classify -q " + inputs + " " + bad + " -o " + dir + "/bad 2> /dev/null")
                      .c_str()),
              0)
        << bad;
  EXPECT_NE(std::system(
                (cli + " classify -q " + inputs + " --classes abc -o " + dir + "/bad 2> /dev/null")
                    .c_str()),
            0);
  EXPECT_NE(std::system((cli + " classify -q " + inputs + " --weighting none2 -o " + dir +
                         "/bad 2> /dev/null")
                            .c_str()),
            0);
  EXPECT_FALSE(std::filesystem::exists(dir + "/bad")) << "nothing written after an error";
}

// Device faults (injected; PoCL never refuses a work group): em_estep is rebuilt with a
// smaller group and gives the same classification, up to the float sums' order.
TEST(DeviceFaults, RefusedWorkGroupsGiveTheSameClassification) {
  const Study st = blobs(2, 12.0, 9);
  ClassifyOptions o;
  o.classes = 4;
  const Classification a = classify(*device(), st, o);
  inject_launch_faults(2, 8, CL_OUT_OF_RESOURCES);  // em_estep at 32 and 16: refused
  const Classification b = classify(*device(), st, o);
  const int faults = injected_launch_faults();
  inject_launch_faults(0, 0, 0);
  EXPECT_EQ(faults, 2);
  EXPECT_EQ(a.labels.bytes, b.labels.bytes);
  ASSERT_EQ(a.probabilities.size(), b.probabilities.size());
  for (size_t i = 0; i < a.probabilities.size(); ++i)
    ASSERT_NEAR(a.probabilities[i], b.probabilities[i], 2e-3) << "value " << i;
}

TEST(DeviceFaults, StudyLargerThanTheDeviceIsRefusedWithSizes) {
  auto d = Device::open();
  const Study st = blobs(2, 12.0, 9);
  limit_memory(*d, 16 << 10, 0);  // pretend 16 KiB per allocation
  ClassifyOptions o;
  o.classes = 3;
  const std::string m = test::error_of([&] { classify(*d, st, o); });
  EXPECT_NE(m.find("classify: EM channel planes needs"), std::string::npos) << m;
  EXPECT_NE(m.find("allows at most 16384 bytes per allocation"), std::string::npos) << m;
}

// No half-written output after an error: with the third file write failing (injected after
// its temporary was written, as a full disk would) classify exits non-zero, names the file,
// and leaves no temporary; the files written before it are complete.
TEST(ClassifyCli, FailedWriteLeavesNoPartialFile) {
  const std::string dir = test::scratch_dir(), cli = VOXFUSE_CLI;
  ASSERT_EQ(test::run(cli + " phantom -q --dims 32 28 36 -o " + dir + "/ph > /dev/null"), 0);
  const std::string ph = dir + "/ph/";
  const std::string cmd = cli + " classify -q " + ph + "unenhanced.nii.gz " + ph +
                          "excretory.nii.gz --mask " + ph + "mask.nii.gz --classes 3 -o " + dir +
                          "/out";
  EXPECT_NE(test::run("VOXFUSE_FAULT_WRITE=3 " + cmd + " 2> " + dir + "/err.txt"), 0);
  std::ifstream in(dir + "/err.txt");
  const std::string err((std::istreambuf_iterator<char>(in)), {});
  EXPECT_NE(err.find("injected by VOXFUSE_FAULT_WRITE"), std::string::npos) << err;
  EXPECT_EQ(test::leftover_temporaries(dir + "/out"), std::vector<std::string>{});
  int complete = 0;
  for (const auto& e : std::filesystem::directory_iterator(dir + "/out")) {
    const std::string f = e.path().string();
    if (f.size() > 7 && f.substr(f.size() - 7) == ".nii.gz") {
      EXPECT_EQ(read_nifti(f).grid.voxels(), 32 * 28 * 36) << f;
      ++complete;
    }
  }
  EXPECT_EQ(complete, 2) << "the two files before the failing one";
  // An output that is a folder fails before anything is written to it.
  std::filesystem::create_directories(dir + "/out2/labels.nii.gz");
  EXPECT_NE(test::run(cmd + "2 2> /dev/null"), 0);
  EXPECT_EQ(test::leftover_temporaries(dir + "/out2"), std::vector<std::string>{});
}

// The environment hooks drive the same paths from the command line: an injected 16 KiB
// allocation limit refuses the study with its sizes, nothing written; refused work groups
// (every launch above 8 items fails once) still classify.
TEST(ClassifyCli, DeviceLimitAndRefusedGroupsFromTheEnvironment) {
  const std::string dir = test::scratch_dir(), cli = VOXFUSE_CLI;
  ASSERT_EQ(test::run(cli + " phantom -q --dims 24 20 28 -o " + dir + "/ph > /dev/null"), 0);
  const std::string cmd =
      cli + " classify -q " + dir + "/ph/excretory.nii.gz --classes 3 -o " + dir + "/out";
  EXPECT_NE(test::run("VOXFUSE_FAULT_MEMORY=16384:0 " + cmd + " 2> " + dir + "/err.txt"), 0);
  std::ifstream in(dir + "/err.txt");
  const std::string err((std::istreambuf_iterator<char>(in)), {});
  EXPECT_NE(err.find("classify: EM channel planes needs"), std::string::npos) << err;
  EXPECT_NE(err.find("allows at most 16384 bytes per allocation"), std::string::npos) << err;
  EXPECT_FALSE(std::filesystem::exists(dir + "/out/labels.nii.gz"));
  EXPECT_EQ(test::run("VOXFUSE_FAULT_LAUNCH=-5:3:8 " + cmd + " 2> " + dir + "/warn.txt"), 0);
  std::ifstream w(dir + "/warn.txt");
  const std::string warn((std::istreambuf_iterator<char>(w)), {});
  EXPECT_NE(warn.find("refused (CL_OUT_OF_RESOURCES); retrying with smaller groups"),
            std::string::npos)
      << warn;
  EXPECT_TRUE(std::filesystem::exists(dir + "/out/labels.nii.gz"));
}
