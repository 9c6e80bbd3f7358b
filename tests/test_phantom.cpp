// Tests of the built-in kidney CT uroscan phantom: determinism, partial-volume fractions,
// labels, noise and tissue statistics, bias field, grid options, errors and NIfTI output.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <filesystem>
#include <memory>
#include <thread>

#include "study/phantom_geometry.hpp"
#include "test_util.hpp"
#include "voxfuse/errors.hpp"
#include "voxfuse/io.hpp"
#include "voxfuse/phantom.hpp"

namespace voxfuse {
namespace {

const char* kPhases[3] = {"unenhanced", "nephrographic", "excretory"};

/// The fast grid of most tests: 40x36x48 at the default spacing (the anatomy shrinks to fit).
PhantomParams small_params() {
  PhantomParams p;
  p.dims = {40, 36, 48};
  return p;
}

/// The stored int16 HU of a channel.
std::vector<int16_t> hu(const Volume& v) {
  std::vector<int16_t> out(v.voxels());
  std::memcpy(out.data(), v.bytes.data(), v.bytes.size());
  return out;
}

/// The stored floats of an f32 volume (fractions).
std::vector<float> floats(const Volume& v) {
  std::vector<float> out(v.voxels());
  std::memcpy(out.data(), v.bytes.data(), v.bytes.size());
  return out;
}

/// Noise-free partial-volume intensity of voxel i in phase p: sum_k f_k mu_k(p).
double clean_hu(const Phantom& ph, const std::vector<std::vector<float>>& f, int64_t i, int p) {
  double sum = 0;
  for (int t = 0; t < kPhantomTissues; ++t) sum += double(f[t][i]) * ph.means[t][p];
  return sum;
}

std::vector<std::vector<float>> all_fractions(const Phantom& ph) {
  std::vector<std::vector<float>> f;
  for (const Volume& v : ph.fractions) f.push_back(floats(v));
  return f;
}

/// Checks the per-voxel invariants: fractions sum to 1, labels = argmax (ties low), mask.
void expect_consistent(const Phantom& ph) {
  const int64_t n = ph.labels.voxels();
  ASSERT_EQ(ph.fractions.size(), size_t(kPhantomTissues));
  ASSERT_TRUE(ph.study.mask.has_value());
  const auto f = all_fractions(ph);
  int64_t bad_sum = 0, bad_label = 0, bad_mask = 0, first_bad = -1;
  for (int64_t i = 0; i < n; ++i) {
    double sum = 0;
    int best = 0;
    for (int t = 0; t < kPhantomTissues; ++t) {
      sum += f[t][i];
      if (f[t][i] > f[best][i]) best = t;
    }
    if (std::fabs(sum - 1.0) > 1e-6) ++bad_sum, first_bad = i;
    if (ph.labels.bytes[i] != best) ++bad_label, first_bad = i;
    if (ph.study.mask->bytes[i] != (ph.labels.bytes[i] > 0 ? 1 : 0)) ++bad_mask, first_bad = i;
  }
  EXPECT_EQ(bad_sum, 0) << "voxels whose fractions do not sum to 1; e.g. voxel " << first_bad;
  EXPECT_EQ(bad_label, 0) << "voxels whose label is not the argmax; e.g. voxel " << first_bad;
  EXPECT_EQ(bad_mask, 0) << "voxels whose mask is not labels > 0; e.g. voxel " << first_bad;
}

// --- The default grid, built once (its build time is measured by bench/, not here) ---

class DefaultPhantom : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    phantom_ = std::make_unique<Phantom>(make_phantom(PhantomParams{}));
  }
  static void TearDownTestSuite() { phantom_.reset(); }
  static std::unique_ptr<Phantom> phantom_;
};
std::unique_ptr<Phantom> DefaultPhantom::phantom_;

TEST_F(DefaultPhantom, StudyShape) {
  const Phantom& ph = *phantom_;
  const Grid& g = ph.study.grid;
  EXPECT_EQ(g.dims, (std::array<int64_t, 3>{132, 119, 155}));
  ASSERT_EQ(ph.study.channel_count(), 3u);
  for (int p = 0; p < 3; ++p) {
    EXPECT_EQ(ph.study.names[p], kPhases[p]);
    EXPECT_EQ(ph.study.channels[p].type, DataType::I16);
    EXPECT_EQ(ph.study.channels[p].bytes.size(), size_t(g.voxels()) * 2);
    EXPECT_EQ(ph.study.channels[p].grid.affine, g.affine);
  }
  EXPECT_EQ(ph.labels.type, DataType::U8);
  EXPECT_EQ(ph.study.mask->type, DataType::U8);
  for (const Volume& f : ph.fractions) EXPECT_EQ(f.type, DataType::F32);
  // Every tissue is present with a sizeable volume.
  std::array<int64_t, kPhantomTissues> count{};
  for (uint8_t l : ph.labels.bytes) ++count[l];
  for (int t = 0; t < kPhantomTissues; ++t) EXPECT_GT(count[t], 2000) << phantom_tissue_name(t);
}

TEST_F(DefaultPhantom, FractionsSumToOneAndLabelsAreArgmax) {
  expect_consistent(*phantom_);
}

TEST_F(DefaultPhantom, PureVoxelStatisticsMatchParameters) {
  const Phantom& ph = *phantom_;
  const double sigma = PhantomParams{}.noise_hu;
  // Rounding to integer HU adds a uniform error of variance 1/12.
  const double sd_expected = std::sqrt(sigma * sigma + 1.0 / 12.0);
  for (int p = 0; p < 3; ++p) {
    const auto v = hu(ph.study.channels[p]);
    for (int t = 0; t < kPhantomTissues; ++t) {
      const auto f = floats(ph.fractions[t]);
      double sum = 0, sum2 = 0;
      int64_t n = 0;
      for (size_t i = 0; i < v.size(); ++i)
        if (f[i] == 1.0f) sum += v[i], sum2 += double(v[i]) * v[i], ++n;
      ASSERT_GT(n, 200) << phantom_tissue_name(t) << " has too few pure voxels";
      const double mean = sum / n, sd = std::sqrt(sum2 / n - mean * mean);
      EXPECT_NEAR(mean, ph.means[t][p], 5 * sigma / std::sqrt(double(n)) + 0.05)
          << phantom_tissue_name(t) << " in " << kPhases[p] << " (" << n << " pure voxels)";
      EXPECT_NEAR(sd, sd_expected, 5 * sigma / std::sqrt(2.0 * n) + 0.05)
          << phantom_tissue_name(t) << " in " << kPhases[p] << " (" << n << " pure voxels)";
    }
    // Gaussian shape, on the 1.5 M pure background voxels: the share of residuals within 1
    // and 2 sd (integer HU, so |r| <= k means |noise| < k + 0.5).
    const auto f = floats(ph.fractions[Background]);
    for (int k : {12, 24}) {
      int64_t inside = 0, n = 0;
      for (size_t i = 0; i < v.size(); ++i)
        if (f[i] == 1.0f) inside += std::abs(v[i] - ph.means[Background][p]) <= k, ++n;
      EXPECT_NEAR(double(inside) / n, std::erf((k + 0.5) / (sigma * std::sqrt(2.0))), 0.003)
          << "share of background residuals within " << k << " HU in " << kPhases[p];
    }
  }
}

TEST_F(DefaultPhantom, HalfResolutionKeepsTissueVolumes) {
  // The same field of view at half the resolution holds the same anatomy: compare each
  // tissue's volume in mm^3 (sum of fractions x voxel volume).
  PhantomParams half;
  half.dims = {66, 60, 78};
  for (int a = 0; a < 3; ++a)
    half.spacing[a] = PhantomParams{}.dims[a] * PhantomParams{}.spacing[a] / half.dims[a];
  const Phantom coarse = make_phantom(half);
  expect_consistent(coarse);
  auto volume_mm3 = [](const Phantom& ph, int t) {
    double sum = 0;
    for (float f : floats(ph.fractions[t])) sum += f;
    const auto& s = ph.study.grid.spacing;
    return sum * s[0] * s[1] * s[2];
  };
  for (int t = 0; t < kPhantomTissues; ++t) {
    const double fine = volume_mm3(*phantom_, t), rough = volume_mm3(coarse, t);
    EXPECT_NEAR(rough / fine, 1.0, t == Collecting ? 0.05 : 0.01)
        << phantom_tissue_name(t) << ": " << fine << " mm^3 vs " << rough << " mm^3";
  }
}

TEST(Phantom, CornerTestMatchesFullSupersampling) {
  // The fast path (pure voxels from the corner test) against supersampling every voxel.
  for (const auto& dims :
       {std::array<int64_t, 3>{40, 36, 48}, std::array<int64_t, 3>{66, 60, 78}}) {
    Grid g;
    g.dims = dims;
    for (int a = 0; a < 3; ++a) g.spacing[a] = phantom::kCanonicalFov[a] / dims[a];
    const phantom::Sampled fast = phantom::sample_fractions(g, 4),
                           full = phantom::sample_fractions(g, 4, false);
    int64_t differ = 0;
    double worst = 0;
    for (int t = 0; t < kPhantomTissues; ++t) {
      double sum_fast = 0, sum_full = 0;
      for (int64_t i = 0; i < g.voxels(); ++i) {
        sum_fast += fast.fractions[t][i], sum_full += full.fractions[t][i];
        worst = std::max(worst, double(std::fabs(fast.fractions[t][i] - full.fractions[t][i])));
        if (t == 0) differ += fast.labels[i] != full.labels[i];
      }
      EXPECT_NEAR(sum_fast / sum_full, 1.0, 0.002) << phantom_tissue_name(t);
    }
    std::printf("%lldx%lldx%lld: %lld labels differ, worst fraction gap %.3f\n", (long long)dims[0],
                (long long)dims[1], (long long)dims[2], (long long)differ, worst);
    EXPECT_LT(differ, g.voxels() / 2000);
  }
}

// --- Determinism and the noise model ---

TEST(Phantom, SameSeedIsByteIdenticalOtherSeedDiffers) {
  const Phantom a = make_phantom(small_params()), b = make_phantom(small_params());
  PhantomParams other = small_params();
  other.seed = 2;
  const Phantom c = make_phantom(other);
  for (int p = 0; p < 3; ++p) {
    EXPECT_EQ(a.study.channels[p].bytes, b.study.channels[p].bytes) << kPhases[p];
    EXPECT_NE(a.study.channels[p].bytes, c.study.channels[p].bytes) << kPhases[p];
  }
  EXPECT_EQ(a.labels.bytes, b.labels.bytes);
  for (int t = 0; t < kPhantomTissues; ++t) EXPECT_EQ(a.fractions[t].bytes, b.fractions[t].bytes);
  // The seed draws the noise only: the anatomy is the same.
  EXPECT_EQ(a.labels.bytes, c.labels.bytes);
  // Different phases draw independent noise: the correlation of the residuals is ~0.
  const auto f = all_fractions(a);
  std::array<std::vector<double>, 3> r;
  for (int p = 0; p < 3; ++p) {
    const auto v = hu(a.study.channels[p]);
    for (size_t i = 0; i < v.size(); ++i) r[p].push_back(v[i] - clean_hu(a, f, i, p));
  }
  double s01 = 0, s00 = 0, s11 = 0;
  for (size_t i = 0; i < r[0].size(); ++i)
    s01 += r[0][i] * r[1][i], s00 += r[0][i] * r[0][i], s11 += r[1][i] * r[1][i];
  EXPECT_LT(std::fabs(s01 / std::sqrt(s00 * s11)), 0.02);
}

TEST(Phantom, NoiseFreeVoxelsArePartialVolumeMixtures) {
  // noise 0 and bias 0: every voxel is round(sum_k f_k mu_k) exactly.
  PhantomParams p = small_params();
  p.noise_hu = 0;
  p.supersample = 3;  // not a power of two: fractions are rounded multiples of 1/27
  const Phantom ph = make_phantom(p);
  expect_consistent(ph);
  const auto f = all_fractions(ph);
  int64_t mixed = 0;
  for (int c = 0; c < 3; ++c) {
    const auto v = hu(ph.study.channels[c]);
    for (size_t i = 0; i < v.size(); ++i) {
      const double want = clean_hu(ph, f, i, c);
      ASSERT_LE(std::fabs(v[i] - want), 0.5 + 1e-3) << "voxel " << i << " in " << kPhases[c];
      if (c == 0 && f[ph.labels.bytes[i]][i] < 1.0f) ++mixed;
    }
  }
  EXPECT_GT(mixed, 1000) << "partial-volume boundary voxels";
}

TEST(Phantom, ContrastScalesTissueDifferences) {
  // Noise-free: a pure voxel holds its (scaled) table value, so the difference between two
  // pure voxels of different tissues scales by the contrast (up to the int16 rounding).
  PhantomParams p = small_params();
  p.noise_hu = 0;
  const Phantom full = make_phantom(p);
  p.contrast = 0.4;
  const Phantom low = make_phantom(p);
  expect_consistent(low);
  const auto f = all_fractions(full);
  for (int c = 0; c < 3; ++c) {
    for (int t = 1; t < kPhantomTissues; ++t)
      EXPECT_NEAR(low.means[t][c] - low.means[0][c], 0.4 * (full.means[t][c] - full.means[0][c]),
                  1e-9)
          << kPhases[c] << " tissue " << t;
    const auto a = hu(full.study.channels[c]), b = hu(low.study.channels[c]);
    int64_t pure_pairs = 0;
    int64_t first_pure[kPhantomTissues];
    std::fill(first_pure, first_pure + kPhantomTissues, -1);
    for (size_t i = 0; i < a.size(); ++i) {
      const int t = full.labels.bytes[i];
      if (f[t][i] != 1.0f) continue;
      if (first_pure[t] < 0) first_pure[t] = int64_t(i);
      for (int u = 0; u < t; ++u) {
        if (first_pure[u] < 0) continue;
        const double d_full = a[i] - a[first_pure[u]], d_low = b[i] - b[first_pure[u]];
        ASSERT_LE(std::fabs(d_low - 0.4 * d_full), 1.0 + 1e-9) << "voxels " << i;
        ++pure_pairs;
      }
    }
    EXPECT_GT(pure_pairs, 1000) << kPhases[c];
  }
  // The labels and fractions do not depend on the contrast.
  EXPECT_EQ(full.labels.bytes, low.labels.bytes);
}

TEST(Phantom, BiasFieldIsSmoothAndSharedByPhases) {
  PhantomParams p;
  p.dims = {66, 60, 78};
  p.spacing = {1.3, 1.3, 1.6};
  const Phantom flat = make_phantom(p);
  p.bias = 0.2;
  const Phantom biased = make_phantom(p);
  const Grid& g = flat.study.grid;
  const auto f = all_fractions(flat);
  // Same noise, so biased - flat = (clean + 1000) * bias * g(x), up to two roundings.
  std::array<std::vector<double>, 3> ratio;
  for (int c = 0; c < 3; ++c) {
    const auto a = hu(flat.study.channels[c]), b = hu(biased.study.channels[c]);
    for (size_t i = 0; i < a.size(); ++i)
      ratio[c].push_back((b[i] - a[i]) / (clean_hu(flat, f, i, c) + 1000.0));
  }
  const auto [lo, hi] = std::minmax_element(ratio[0].begin(), ratio[0].end());
  EXPECT_GT(*hi - *lo, 0.15) << "the field should vary by a good part of 2 * bias";
  EXPECT_LE(*hi, 0.2 + 0.003);
  EXPECT_GE(*lo, -0.2 - 0.003);
  double max_step = 0, max_phase_gap = 0;
  for (int64_t z = 0; z < g.dims[2]; ++z)
    for (int64_t y = 0; y < g.dims[1]; ++y)
      for (int64_t x = 0; x + 1 < g.dims[0]; ++x) {
        const int64_t i = g.index(x, y, z);
        max_step = std::max(max_step, std::fabs(ratio[0][i + 1] - ratio[0][i]));
        for (int c = 1; c < 3; ++c)
          max_phase_gap = std::max(max_phase_gap, std::fabs(ratio[c][i] - ratio[0][i]));
      }
  // Smooth: the field changes by under 2% of the attenuation between neighbours.
  EXPECT_LT(max_step, 0.02);
  EXPECT_LT(max_phase_gap, 0.003) << "the same field in every phase";
  EXPECT_EQ(flat.labels.bytes, biased.labels.bytes);
}

// --- Grid options ---

TEST(Phantom, DimsAndSpacingAreHonoured) {
  PhantomParams p = small_params();
  p.spacing = {1.0, 0.9, 1.2};
  const Phantom ph = make_phantom(p);
  const Grid& g = ph.study.grid;
  EXPECT_EQ(g.dims, p.dims);
  EXPECT_EQ(g.spacing, p.spacing);
  // Affine diag(spacing), centred on the origin.
  for (int a = 0; a < 3; ++a) {
    EXPECT_DOUBLE_EQ(g.affine[5 * a], p.spacing[a]);
    EXPECT_DOUBLE_EQ(g.affine[4 * a + 3], -0.5 * (p.dims[a] - 1) * p.spacing[a]);
  }
  EXPECT_EQ(ph.labels.voxels(), 40 * 36 * 48);
  expect_consistent(ph);
  std::array<int64_t, kPhantomTissues> count{};
  for (uint8_t l : ph.labels.bytes) ++count[l];
  for (int t = 0; t < kPhantomTissues; ++t)
    EXPECT_GT(count[t], 5) << phantom_tissue_name(t) << " missing on a 40x36x48 grid";
}

TEST(Phantom, RejectsBadParameters) {
  auto bad = [](auto edit) {
    PhantomParams p = small_params();
    edit(p);
    return p;
  };
  const std::vector<PhantomParams> cases = {
      bad([](PhantomParams& p) { p.dims[0] = 7; }),
      bad([](PhantomParams& p) { p.dims[2] = 2049; }),
      bad([](PhantomParams& p) { p.spacing[1] = 0; }),
      bad([](PhantomParams& p) { p.spacing[2] = -1; }),
      bad([](PhantomParams& p) { p.supersample = 0; }),
      bad([](PhantomParams& p) { p.supersample = 9; }),
      bad([](PhantomParams& p) { p.noise_hu = -1; }),
      bad([](PhantomParams& p) { p.bias = 1.0; }),
      bad([](PhantomParams& p) { p.bias = -1.5; }),
      bad([](PhantomParams& p) { p.noise_hu = std::nan(""); }),
      bad([](PhantomParams& p) { p.contrast = 0; }),
      bad([](PhantomParams& p) { p.contrast = -0.5; }),
  };
  for (size_t i = 0; i < cases.size(); ++i) {
    try {
      make_phantom(cases[i]);
      ADD_FAILURE() << "case " << i << " did not throw";
    } catch (const Error& e) {
      const std::string what = e.what();
      EXPECT_EQ(what.rfind("phantom: ", 0), 0u) << what;
      EXPECT_EQ(what.find('\n'), std::string::npos) << what;
    }
  }
}

// --- Design of the scene ---

TEST(Phantom, TissueNames) {
  const char* want[] = {"background", "fat", "cortex", "medulla", "collecting"};
  for (int t = 0; t < kPhantomTissues; ++t) EXPECT_STREQ(phantom_tissue_name(t), want[t]);
  EXPECT_STREQ(phantom_tissue_name(7), "unknown");
}

TEST(Phantom, MaterialsComeFromTheNamedTissues) {
  const std::vector<Material> vol = phantom_materials(), surf = phantom_surface_materials();
  ASSERT_EQ(vol.size(), size_t(kPhantomTissues));
  ASSERT_EQ(surf.size(), size_t(kPhantomTissues));
  for (int t = 0; t < kPhantomTissues; ++t) {
    SCOPED_TRACE(phantom_tissue_name(t));
    const Material* named = tissue_material(phantom_tissue_name(t));
    ASSERT_NE(named, nullptr);
    EXPECT_EQ(vol[t].colour, named->colour);
    EXPECT_EQ(vol[t].opacity, named->opacity);
    EXPECT_EQ(surf[t].colour, vol[t].colour);  // the same colours, other opacities
  }
  EXPECT_EQ(vol[Background].opacity, 0.0f);
  EXPECT_EQ(vol[Fat].opacity, 0.0f);  // the first paper drops fat
  EXPECT_LT(vol[Cortex].opacity, vol[Medulla].opacity);
  EXPECT_LT(vol[Medulla].opacity, vol[Collecting].opacity);
  EXPECT_EQ(surf[Cortex].opacity, 0.3f);
  EXPECT_EQ(surf[Medulla].opacity, 0.5f);
  EXPECT_EQ(surf[Collecting].opacity, 0.9f);
  EXPECT_EQ(tissue_material("csf"), nullptr);
  EXPECT_EQ(tissue_material("Cortex"), nullptr);  // names as the phantom spells them
}

TEST(Phantom, AnatomyAtLandmarks) {
  // Points of the canonical frame (see phantom_geometry.cpp).
  const phantom::Anatomy a;
  EXPECT_EQ(a.label({-14, 0, 0}), Collecting) << "renal pelvis";
  EXPECT_EQ(a.label({27, 0, 0}), Cortex) << "lateral cortex";
  EXPECT_EQ(a.label({-6, 0, 20}), Fat) << "renal sinus";
  EXPECT_EQ(a.label({-20, 0, 12}), Fat) << "hilum notch";
  EXPECT_EQ(a.label({34, 0, 0}), Fat) << "perirenal fat";
  EXPECT_EQ(a.label({40, 35, 55}), Background);
  EXPECT_EQ(a.label({-28.4, 0, -26}), Collecting) << "ureter";
  EXPECT_EQ(a.label({0, 0, 60}), Background);
  // Half the field of view: the same anatomy at half the size.
  const phantom::Anatomy half({phantom::kCanonicalFov[0] / 2, phantom::kCanonicalFov[1] / 2,
                               phantom::kCanonicalFov[2] / 2});
  EXPECT_EQ(half.label({-7, 0, 0}), Collecting);
  EXPECT_EQ(half.label({13.5, 0, 0}), Cortex);
}

TEST(Phantom, PhasesAreNeededTogether) {
  // With the default noise, no single phase separates every pair of the four tissues by
  // 4 sd, while the three phases together separate every pair by 5 sd.
  const Phantom ph = make_phantom(small_params());
  const double sigma = PhantomParams{}.noise_hu;
  for (int p = 0; p < 3; ++p) {
    double closest = 1e9;
    for (int a = Fat; a < kPhantomTissues; ++a)
      for (int b = a + 1; b < kPhantomTissues; ++b)
        closest = std::min(closest, std::fabs(ph.means[a][p] - ph.means[b][p]));
    EXPECT_LT(closest, 4 * sigma) << kPhases[p] << " alone separates all four tissues";
  }
  for (int a = Fat; a < kPhantomTissues; ++a)
    for (int b = a + 1; b < kPhantomTissues; ++b) {
      double d2 = 0;
      for (int p = 0; p < 3; ++p) d2 += std::pow(ph.means[a][p] - ph.means[b][p], 2);
      EXPECT_GE(std::sqrt(d2), 5 * sigma)
          << phantom_tissue_name(a) << " vs " << phantom_tissue_name(b);
    }
}

// --- Output ---

TEST(Phantom, WritesNifti) {
  const Phantom ph = make_phantom(small_params());
  const std::string dir = test::scratch_dir() + "/out";
  const auto paths = write_phantom(ph, dir);
  const std::vector<std::string> stems = {"unenhanced",
                                          "nephrographic",
                                          "excretory",
                                          "labels",
                                          "mask",
                                          "fraction_background",
                                          "fraction_fat",
                                          "fraction_cortex",
                                          "fraction_medulla",
                                          "fraction_collecting"};
  ASSERT_EQ(paths.size(), stems.size());
  for (size_t i = 0; i < stems.size(); ++i) {
    EXPECT_EQ(std::filesystem::path(paths[i]).filename().string(), stems[i] + ".nii.gz");
    EXPECT_TRUE(std::filesystem::exists(paths[i])) << paths[i];
  }
  // Read back: same grid and bytes.
  const Volume excretory = read_nifti(paths[2]);
  EXPECT_EQ(excretory.type, DataType::I16);
  EXPECT_EQ(excretory.grid.dims, ph.study.grid.dims);
  EXPECT_LT(grid_difference(excretory.grid, ph.study.grid), 1e-4);
  EXPECT_EQ(excretory.bytes, ph.study.channels[2].bytes);
  EXPECT_EQ(read_nifti(paths[3]).bytes, ph.labels.bytes);
  EXPECT_EQ(read_nifti(paths[7]).bytes, ph.fractions[Cortex].bytes);
}

}  // namespace
}  // namespace voxfuse
