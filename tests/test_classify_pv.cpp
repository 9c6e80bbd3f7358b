// Partial-volume (mixel) classes (host/classify/em_partial_volume.cpp): the M-step keeps a
// mixel's mean and covariance tied to its two classes, folding gives each half, the pairs are
// the neighbouring classes, the noise estimate, a phantom with real partial volume (its voxels
// averaged from a finer crisp image), and SRI24.
#include <gtest/gtest.h>

#include <cmath>
#include <random>

#include "classify/em_internal.hpp"
#include "classify_test_util.hpp"
#include "test_util.hpp"
#include "voxfuse/classify.hpp"
#include "voxfuse/io.hpp"
#include "voxfuse/phantom.hpp"

using namespace voxfuse;

namespace {

std::shared_ptr<Device> device() {
  static std::shared_ptr<Device> d = Device::open();
  return d;
}

// Two pure classes (1 channel) and their mixel, with the statistics of known voxels.
TEST(PartialVolume, MstepTiesTheMixelToItsClasses) {
  em::Model prev;
  prev.n = 1;
  prev.K = 3;
  prev.mean = {{0.0}, {4.0}, {2.0}};
  prev.cov = {{1.0}, {1.0}, {0.5}};
  prev.weight = {0.4, 0.4, 0.2};
  prev.mix = {{0, 1}};
  prev.mix_noise = {0.2};
  em::Stats s(1, 3);
  // Class 1: 10 voxels of mean 1, sum of squares 10 * (1 + 4) (variance 4).
  // Class 2: 30 voxels of mean 5, variance 1. Mixel: 20 voxels anywhere (ignored but weight).
  s.r = {10, 30, 20};
  s.rx = {10, 150, 7};
  s.rxx = {50, 30 * 26.0, 99};
  const double floor = 0.01;
  const em::Model m = em::mstep(s, prev, Covariance::Diagonal, floor, nullptr, nullptr);
  ASSERT_EQ(m.K, 3);
  EXPECT_NEAR(m.mean[0][0], 1.0, 1e-12);
  EXPECT_NEAR(m.mean[1][0], 5.0, 1e-12);
  EXPECT_NEAR(m.cov[0][0], 4.0 + floor, 1e-12);
  EXPECT_NEAR(m.cov[1][0], 1.0 + floor, 1e-12);
  // Mean (1 + 5) / 2; covariance (4.01 + 1.01) / 4 + 0.2 / 2 + floor.
  EXPECT_NEAR(m.mean[2][0], 3.0, 1e-12);
  EXPECT_NEAR(m.cov[2][0], 5.02 / 4 + 0.1 + floor, 1e-12);
  EXPECT_NEAR(m.weight[2], 20.0 / 60, 1e-12);
  EXPECT_NEAR(m.weight[0] + m.weight[1] + m.weight[2], 1.0, 1e-12);
}

TEST(PartialVolume, FoldingGivesHalfToEachClass) {
  em::Model m;
  m.n = 1;
  m.K = 5;  // classes 0..2, mixels (0,1) and (1,2)
  m.mean = {{0}, {1}, {2}, {0.5}, {1.5}};
  m.cov.assign(5, {1.0});
  m.weight = {0.2, 0.2, 0.2, 0.3, 0.1};
  m.mix = {{0, 1}, {1, 2}};
  std::vector<float> post = {0.1f, 0.0f, 0.0f, 0.9f, 0.0f,   // mostly mixel (0,1)
                             0.0f, 0.0f, 0.3f, 0.0f, 0.7f};  // mostly mixel (1,2)
  std::vector<uint8_t> labels(2);
  em::fold_mixes(&m, &post, &labels);
  ASSERT_EQ(m.K, 3);
  ASSERT_EQ(post.size(), 6u);
  const float want[6] = {0.55f, 0.45f, 0.0f, 0.0f, 0.35f, 0.65f};
  for (int i = 0; i < 6; ++i) EXPECT_NEAR(post[i], want[i], 1e-6) << i;
  EXPECT_EQ(labels[0], 1);
  EXPECT_EQ(labels[1], 3);
  EXPECT_NEAR(m.weight[0], 0.35, 1e-12);
  EXPECT_NEAR(m.weight[1], 0.4, 1e-12);
  EXPECT_NEAR(m.weight[2], 0.25, 1e-12);
  EXPECT_TRUE(m.mix.empty());
}

TEST(PartialVolume, PairsAreTheNeighbouringClasses) {
  em::Model m;
  m.n = 2;
  m.K = 4;
  // Along a line in the first channel, listed out of order: 3 < 0 < 2 < 1.
  m.mean = {{1, 0}, {9, 0}, {4, 0}, {-3, 0}};
  m.cov.assign(4, {1, 0, 0, 1});
  m.weight.assign(4, 0.25);
  const auto pairs = em::neighbouring_pairs(m, Covariance::Diagonal);
  const std::vector<std::array<int, 2>> want = {{0, 2}, {0, 3}, {1, 2}};
  EXPECT_EQ(pairs, want);
}

TEST(PartialVolume, NoiseEstimateIgnoresStructure) {
  // A step edge of height 10 and a ramp under noise of sd 0.3: the median difference
  // is the noise's.
  em::Data d;
  d.n = 1;
  d.box_dims = {40, 30, 20};
  std::mt19937_64 rng(3);
  std::normal_distribution<double> z(0, 0.3);
  for (int64_t k = 1; k < 19; ++k)
    for (int64_t j = 1; j < 29; ++j)
      for (int64_t i = 1; i < 39; ++i) {
        d.box_index.push_back(int32_t(i + 40 * (j + 30 * k)));
        d.x.push_back(float((i < 20 ? 0.0 : 10.0) + 0.02 * j + z(rng)));
      }
  d.voxels = int64_t(d.box_index.size());
  const std::vector<double> v = em::noise_variance(d);
  EXPECT_NEAR(std::sqrt(v[0]), 0.3, 0.3 * 0.06);
}

// A two-tissue phantom with true partial volume: a ball of tissue B in tissue A drawn at 4x
// the resolution and averaged to the study's voxels (each voxel's value is the mean of its
// 64 sub-voxels' tissue values), then noise. truth: the majority tissue of the voxel.
Study pv_phantom(double noise_sd, Volume* truth) {
  Grid g;
  g.dims = {40, 40, 40};
  g.spacing = {1.0, 1.0, 1.0};
  g.affine = affine_from_spacing(g.spacing);
  std::mt19937_64 rng(5);
  std::normal_distribution<double> z(0, noise_sd);
  // Tissue values (A, B) in two channels; spread within a tissue sd 2.
  const double a[2] = {100, 40}, b[2] = {160, 90};
  std::normal_distribution<double> tissue(0, 2.0);
  std::vector<float> c0(g.voxels()), c1(g.voxels()), t(g.voxels());
  for (int64_t zv = 0; zv < 40; ++zv)
    for (int64_t y = 0; y < 40; ++y)
      for (int64_t x = 0; x < 40; ++x) {
        int inside = 0;
        for (int s = 0; s < 64; ++s) {
          const double px = x + (s % 4 + 0.5) / 4, py = y + (s / 4 % 4 + 0.5) / 4,
                       pz = zv + (s / 16 + 0.5) / 4;
          const double r =
              std::sqrt((px - 20) * (px - 20) + (py - 20) * (py - 20) + (pz - 20) * (pz - 20));
          // Two shells of B: a ball of radius 7 and a shell from 11 to 14 voxels.
          inside += r < 7 || (r > 11 && r < 14);
        }
        const double f = inside / 64.0;
        const int64_t i = g.index(x, y, zv);
        const double e = tissue(rng);
        c0[i] = float((1 - f) * a[0] + f * b[0] + e + z(rng));
        c1[i] = float((1 - f) * a[1] + f * b[1] + e + z(rng));
        t[i] = f > 0.5 ? 2 : 1;
      }
  *truth = Volume::from_float_as(g, t, DataType::U8);
  return make_study({Volume::from_float(g, c0), Volume::from_float(g, c1)}, {"c0", "c1"});
}

double mean_dice(const Classification& c, const Volume& truth) {
  return 0.5 * (dice(c.labels, truth, 1) + dice(c.labels, truth, 2));
}

TEST(PartialVolume, PhantomWithPartialVolumeIsClassifiedBetter) {
  Volume truth;
  const Study st = pv_phantom(2.0, &truth);
  ClassifyOptions o;
  o.classes = 2;
  o.partial_volume = PartialVolumeMode::Off;
  const Classification off = classify(*device(), st, o);
  o.partial_volume = PartialVolumeMode::Auto;
  const Classification on = classify(*device(), st, o);
  const double d_off = mean_dice(off, truth), d_on = mean_dice(on, truth);
  std::printf("pv phantom, noise sd 2: mean dice %.3f off, %.3f auto\n", d_off, d_on);
  ASSERT_EQ(on.partial_volume.size(), 1u);
  EXPECT_TRUE(on.partial_volume[0].kept);
  EXPECT_GT(on.partial_volume[0].separation, kMixSeparation);
  EXPECT_GT(on.partial_volume[0].weight, 0.02);
  EXPECT_GT(d_on, d_off + 0.01);
  // The outputs are the two pure classes; the fractions add up to 1.
  ASSERT_EQ(on.classes, 2);
  const int64_t G = st.grid.voxels();
  for (int64_t i = 0; i < G; i += 97)
    EXPECT_NEAR(on.probabilities[i] + on.probabilities[G + i], 1.0f, 1e-5f);
}

// The phantom at noise sd 2, its two classes (pure) and the model with their mixel class (m).
struct MixelCase {
  Volume truth;
  Study st = pv_phantom(2.0, &truth);
  em::Data d = em::prepare(st, nullptr);
  em::Model pure = two_classes(d.n);
  em::Model m = with_mixel(pure);

  static em::Model two_classes(int n) {
    em::Model pure;
    pure.n = n;
    pure.K = 2;
    pure.mean = {{-0.8, -0.8}, {0.9, 0.9}};
    pure.cov = {{0.1, 0.0, 0.0, 0.1}, {0.1, 0.0, 0.0, 0.1}};
    pure.weight = {0.7, 0.3};
    return pure;
  }
  static em::Model with_mixel(const em::Model& pure) {
    em::Model m = em::with_mixes(pure, {{{0, 1}}}, 0.1);
    m.mix_noise = {0.01, 0.01};
    em::set_mix_terms(&m, 1e-3);
    return m;
  }
};

// em_estep with a mixel class sums only its weight (its moments follow the pure classes'):
// r of every class and the pure classes' moments match the double reference; the mixel's
// moments come back 0. A second DeviceEm on the first one's planes gives the same fit.
TEST(PartialVolume, DeviceSumsOnlyTheMixelWeight) {
  constexpr test::Tolerance kStats{1e-2, 2e-5};  // float sums against double, 64000 voxels
  const MixelCase c;
  const em::Data& d = c.d;
  const em::Model& m = c.m;
  NeighbourhoodOptions nb;
  em::DeviceEm dev(*device(), d, m.K, Covariance::Diagonal, nb, -1, 1);
  std::vector<double> ref1(d.box_voxels() * m.K, 0.0), ref2(ref1);
  em::reference_estep(d, m, Covariance::Diagonal, nb, false, ref1, &ref1);
  dev.estep(m, false);
  em::reference_estep(d, m, Covariance::Diagonal, nb, true, ref1, &ref2);
  const double ll = dev.estep(m, true);
  const em::Stats a = dev.statistics(), b = em::reference_stats(d, m.K, ref2, true);
  const int n = d.n;
  for (int k = 0; k < m.K; ++k) {
    EXPECT_TRUE(kStats.ok(a.r[k], b.r[k])) << "sum r, class " << k;
    for (int c = 0; c < n; ++c) {
      const double rx = k < 2 ? b.rx[k * n + c] : 0.0;
      const double rxx = k < 2 ? b.rxx[(k * n + c) * n + c] : 0.0;
      EXPECT_TRUE(kStats.ok(a.rx[k * n + c], rx)) << "class " << k << " channel " << c;
      EXPECT_TRUE(kStats.ok(a.rxx[(k * n + c) * n + c], rxx)) << "class " << k;
    }
  }
  EXPECT_GT(std::fabs(b.rx[2 * n]), 1.0) << "the mixel has moments the kernel leaves out";
  em::DeviceEm again(*device(), d, m.K, Covariance::Diagonal, nb, -1, 1, dev.planes());
  again.estep(m, false);
  EXPECT_EQ(again.estep(m, true), ll);
}

// The mixel stage takes over the posterior sets the pure stage made with room for it: the same
// buffers, only the added plane cleared, and the same E-steps as on sets of its own (the pure
// stage's posteriors left in them are never read). A stage with more classes than the room
// makes sets of its own.
TEST(PartialVolume, ALaterStageTakesThePosteriorSetsOver) {
  const MixelCase c;
  const em::Data& d = c.d;
  const em::Model &pure = c.pure, &m = c.m;
  NeighbourhoodOptions nb;
  em::DeviceEm first(*device(), d, 2, Covariance::Diagonal, nb, -1, 0, nullptr, 3);
  first.estep(pure, false);
  first.estep(pure, true);
  const cl_mem sets[2] = {first.planes()->post[0](), first.planes()->post[1]()};
  EXPECT_EQ(first.planes()->post_capacity, 3);
  EXPECT_EQ(first.planes()->post_zeroed, 2);

  em::DeviceEm taken(*device(), d, m.K, Covariance::Diagonal, nb, -1, 1, first.planes());
  EXPECT_EQ(taken.planes()->post[0](), sets[0]);
  EXPECT_EQ(taken.planes()->post[1](), sets[1]);
  EXPECT_EQ(taken.planes()->post_zeroed, 3);
  em::DeviceEm own(*device(), d, m.K, Covariance::Diagonal, nb, -1, 1);
  EXPECT_EQ(taken.estep(m, false), own.estep(m, false));
  for (int it = 0; it < 3; ++it) EXPECT_EQ(taken.estep(m, true), own.estep(m, true)) << it;
  std::vector<float> pt, po;
  std::vector<uint8_t> lt, lo;
  taken.results(&pt, &lt);
  own.results(&po, &lo);
  EXPECT_EQ(pt, po);
  EXPECT_EQ(lt, lo);

  em::DeviceEm more(*device(), d, 4, Covariance::Diagonal, nb, -1, 0, taken.planes());
  EXPECT_NE(more.planes()->post[0](), sets[0]);
  EXPECT_EQ(more.planes()->post_capacity, 4);
}

TEST(PartialVolume, AutoLeavesOutAMixelTheNoiseHides) {
  Volume truth;
  // Tissue means 60 apart, noise sd 25: a mixel 30 from each is not 2 sd away.
  const Study st = pv_phantom(25.0, &truth);
  ClassifyOptions o;
  o.classes = 2;
  const Classification c = classify(*device(), st, o);
  ASSERT_EQ(c.partial_volume.size(), 1u);
  EXPECT_FALSE(c.partial_volume[0].kept);
  EXPECT_LT(c.partial_volume[0].separation, kMixSeparation);
  o.partial_volume = PartialVolumeMode::Off;
  const Classification off = classify(*device(), st, o);
  EXPECT_EQ(c.labels.bytes, off.labels.bytes);
}

// SRI24 T1+PD+T2, the defaults: the floor sits below the figure measured when this test was
// written (mean Dice 0.921; 0.874 without mixel classes).
TEST(RealData, Sri24WithPartialVolume) {
  VOXFUSE_REQUIRE_DATA("sri24");
  Volume truth;
  const Study st = test::sri24_with_mask(data_root, &truth);
  ClassifyOptions o;
  o.classes = 3;
  const Classification c = classify(*device(), st, o);
  double sum = 0;
  for (int k = 1; k <= 3; ++k) sum += dice(c.labels, truth, k);
  std::printf("sri24 defaults: mean dice %.3f\n", sum / 3);
  EXPECT_GT(sum / 3, 0.91);
  ASSERT_EQ(c.partial_volume.size(), 2u);
  EXPECT_TRUE(c.partial_volume[0].kept && c.partial_volume[1].kept);
}

}  // namespace

namespace {

double tissue_dice(const Classification& c, const Phantom& ph, int tissue) {
  // The class whose mean is nearest the tissue's true HU means (classes are unnamed).
  int best = 0;
  double cost = 1e300;
  for (int k = 0; k < c.classes; ++k) {
    double e = 0;
    for (int ch = 0; ch < c.channels; ++ch)
      e += std::pow(c.model[k].mean[ch] - ph.means[tissue][ch], 2);
    if (e < cost) cost = e, best = k;
  }
  int64_t both = 0, a = 0, b = 0;
  for (size_t i = 0; i < c.labels.bytes.size(); ++i) {
    const bool x = c.labels.bytes[i] == best + 1, y = ph.labels.bytes[i] == tissue;
    both += x && y;
    a += x;
    b += y;
  }
  return a + b > 0 ? 2.0 * double(both) / double(a + b) : 0.0;
}

}  // namespace

// The kidney phantom (its mask holds fat and kidney, the tissues' means given): the mixel
// between fat and medulla, which lie next to each other in value but not in space, takes the
// medulla over (its share falls from 0.11 to 0.04 at the demo's size). Auto then fits the
// study without mixels: the medulla keeps its Dice.
TEST(PartialVolume, AMixelThatTakesATissueOverIsDropped) {
  const Phantom ph = make_phantom(PhantomParams{});  // the demo's (smaller ones blur the medulla)
  ClassifyOptions o;
  o.classes = kPhantomTissues - 1;
  for (int t = 1; t < kPhantomTissues; ++t)
    o.init_means.push_back({ph.means[t][0], ph.means[t][1], ph.means[t][2]});
  o.partial_volume = PartialVolumeMode::Off;
  const Classification off = classify(*device(), ph.study, o);
  o.partial_volume = PartialVolumeMode::On;
  const Classification on = classify(*device(), ph.study, o);
  o.partial_volume = PartialVolumeMode::Auto;
  const Classification automatic = classify(*device(), ph.study, o);
  const int medulla = 3;  // fat 1, cortex 2, medulla 3, collecting 4
  const double d_off = tissue_dice(off, ph, medulla), d_on = tissue_dice(on, ph, medulla),
               d_auto = tissue_dice(automatic, ph, medulla);
  std::printf("kidney phantom medulla dice: %.3f off, %.3f on, %.3f auto\n", d_off, d_on, d_auto);
  EXPECT_GT(d_off, 0.6);
  EXPECT_LT(d_on, d_off - 0.2) << "the mixels take the medulla over";
  EXPECT_NEAR(d_auto, d_off, 0.02);
  bool warned = false;
  for (const auto& w : automatic.warnings)
    warned = warned || w.find("took class") != std::string::npos;
  EXPECT_TRUE(warned);
  for (const auto& m : automatic.partial_volume) EXPECT_FALSE(m.kept);
}
