// The channel-subset ensemble (host/classify/em_ensemble.cpp): its maps are the average of the
// single fits on the whole study and on each subset holding the best-separating channel (from
// the whole fit's class means), its labels their argmax, its quantised maps add up to the full
// scale; where it does not apply it leaves the one fit as it was.
#include <gtest/gtest.h>

#include <cmath>
#include <random>

#include "test_util.hpp"
#include "voxfuse/classify.hpp"

using namespace voxfuse;

namespace {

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

TEST(Ensemble, AveragesTheSubsetFits) {
  const Study st = slabs(2, 14.0);
  ClassifyOptions o;
  o.classes = 3;
  const Classification one = classify(*device(), st, o);
  o.ensemble = true;
  const Classification ens = classify(*device(), st, o);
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
  int64_t differs = 0;
  for (int64_t i = 0; i < G; ++i) {
    float sum = 0, best = -1;
    int label = 0;
    for (int k = 0; k < 3; ++k) {
      const float p = ens.probabilities[k * G + i];
      EXPECT_TRUE(kAverage.ok(p, 0.5 * (one.probabilities[k * G + i] + other[k * G + i])))
          << "voxel " << i << " class " << k;
      sum += p;
      if (p > best) best = p, label = k + 1;
    }
    EXPECT_NEAR(sum, 1.0f, 1e-5f);
    EXPECT_EQ(ens.labels.bytes[i], label);
    differs += ens.labels.bytes[i] != one.labels.bytes[i];
  }
  // The noise leaves the two fits' labels apart somewhere, so the average is not either one.
  EXPECT_GT(differs, 0);
  EXPECT_GT(ens.seconds.at("ensemble"), 0.0);
}

TEST(Ensemble, QuantisedMapsAddUpToTheFullScale) {
  const Study st = slabs(3, 10.0);
  ClassifyOptions o;
  o.classes = 3;
  o.ensemble = true;
  o.storage = ProbabilityType::U8;
  const Classification c = classify(*device(), st, o);
  // Three channels: the best one with none, either or both of the other two, less the whole.
  ASSERT_EQ(c.ensemble.size(), 3u);
  const int64_t G = st.grid.voxels();
  for (int64_t i = 0; i < G; ++i) {
    int sum = 0;
    for (int k = 0; k < 3; ++k) sum += c.quantised[k * G + i];
    ASSERT_EQ(sum, 255) << "voxel " << i;
  }
}

TEST(Ensemble, MoreThanFourChannelsKeepTheOneFit) {
  const Study st = slabs(5, 10.0);
  ClassifyOptions o;
  o.classes = 3;
  const Classification one = classify(*device(), st, o);
  o.ensemble = true;
  const Classification c = classify(*device(), st, o);
  EXPECT_TRUE(c.ensemble.empty());
  ASSERT_FALSE(c.warnings.empty());
  EXPECT_NE(c.warnings.back().find("at most 4 channels"), std::string::npos) << c.warnings.back();
  EXPECT_EQ(c.probabilities, one.probabilities);
}

}  // namespace
