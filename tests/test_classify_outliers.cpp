// The outlier (lesion) class (common/em_outlier.h): the E-step with it against the scalar
// reference, a synthetic study with an implanted bright blob (its own class) and one without
// (no spurious class), the channel-subset ensemble with it, the command line, and real patients.
#include <gtest/gtest.h>

#include <algorithm>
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

// Declared tolerances of the float kernel against the double reference.
constexpr test::Tolerance kLogLik{1e-2, 2e-6};
constexpr test::Tolerance kPosterior{2e-4, 0};
constexpr test::Tolerance kStat{1e-3, 2e-5};

std::shared_ptr<Device> device() {
  static std::shared_ptr<Device> d = Device::open();
  return d;
}

// Three tissues (two half-spaces and the rest) in T1, T2 and FLAIR with Gaussian noise (sd 5);
// with a blob, a ball of radius 6 voxels bright on FLAIR (8 sd above the brightest tissue).
// truth: 1 inside the blob.
Study patient(bool blob, std::vector<uint8_t>* truth = nullptr) {
  Grid g;
  g.dims = {44, 40, 32};
  g.spacing = {1.0, 1.0, 1.0};
  g.affine = affine_from_spacing(g.spacing);
  std::mt19937_64 rng(11);
  std::normal_distribution<double> noise(0, 5);
  const double means[4][3] = {{30, 100, 50}, {60, 60, 70}, {90, 40, 60}, {70, 75, 110}};
  std::vector<std::vector<float>> ch(3, std::vector<float>(g.voxels()));
  if (truth) truth->assign(g.voxels(), 0);
  for (int64_t z = 0; z < g.dims[2]; ++z)
    for (int64_t y = 0; y < g.dims[1]; ++y)
      for (int64_t x = 0; x < g.dims[0]; ++x) {
        const double dx = x - 28.0, dy = y - 14.0, dz = z - 16.0;
        int k = x < 14 ? 0 : y > 22 ? 1 : 2;
        if (blob && dx * dx + dy * dy + dz * dz < 36) k = 3;
        if (truth) (*truth)[g.index(x, y, z)] = k == 3;
        for (int c = 0; c < 3; ++c) ch[c][g.index(x, y, z)] = float(means[k][c] + noise(rng));
      }
  std::vector<Volume> vols;
  for (int c = 0; c < 3; ++c) vols.push_back(Volume::from_float(g, ch[c]));
  return make_study(std::move(vols), {"T1", "T2", "FLAIR"});
}

double dice_of(const Volume& labels, int k, const std::vector<uint8_t>& truth) {
  int64_t both = 0, a = 0, b = 0;
  for (size_t i = 0; i < truth.size(); ++i) {
    const bool p = std::lround(labels.value(int64_t(i))) == k;
    both += p && truth[i];
    a += p;
    b += truth[i];
  }
  return 2.0 * double(both) / double(a + b);
}

struct CliRun {
  int status = -1;
  std::string err;
};
CliRun cli(const std::string& dir, const std::string& args) {
  const std::string e = dir + "/stderr.txt";
  const int w = std::system(
      ("cd '" + dir + "' && " + VOXFUSE_CLI + " " + args + " > /dev/null 2> " + e).c_str());
  CliRun r;
  r.status = WIFEXITED(w) ? WEXITSTATUS(w) : -1;
  std::ifstream in(e);
  r.err.assign(std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>());
  return r;
}

}  // namespace

// kappa from the chi-square tail: 2 degrees of freedom have Q = exp(-x / 2) exactly; 4 have
// Q = exp(-x / 2) (1 + x / 2).
TEST(OutlierModel, DistanceFromTheChiSquareTail) {
  EXPECT_NEAR(em::outlier_distance(2, 0.015), std::sqrt(-2 * std::log(0.015)), 1e-6);
  const double k4 = em::outlier_distance(4, 0.015), x = k4 * k4;
  EXPECT_NEAR(std::exp(-x / 2) * (1 + x / 2), 0.015, 1e-9);
  EXPECT_GT(em::outlier_distance(4, 0.001), k4);
}

// Lesion channels by name: a word FLAIR, else T2F, else T2; "regtoFLAIR" is not one.
TEST(OutlierModel, LesionChannelByName) {
  EXPECT_EQ(em::lesion_channel({"T1_regtoFLAIR", "T2_regtoFLAIR", "FLAIR_brain"}), 2);
  EXPECT_EQ(em::lesion_channel({"Flair_subtrMeanDivStd", "T1c"}), 0);
  EXPECT_EQ(em::lesion_channel({"t1n", "t2f", "t2w"}), 1);
  EXPECT_EQ(em::lesion_channel({"spgr", "T2"}), 1);
  EXPECT_EQ(em::lesion_channel({"spgr", "erly", "late"}), -1);
}

// em_estep with the outlier class against reference_estep: plain and weighted E-steps,
// diagonal and full covariances, posteriors and M-step statistics.
TEST(OutlierKernel, MatchesReference) {
  const Study st = patient(true);
  const em::Data d = em::prepare(st, nullptr);
  for (Covariance cov : {Covariance::Diagonal, Covariance::Full}) {
    ClassifyOptions o;
    o.covariance = cov;
    const em::Model m = em::with_outlier(em::initialise(d, 3, o, nullptr), 2, cov, o.outliers);
    ASSERT_EQ(m.K, 4);
    em::DeviceEm dev(*device(), d, 4, cov, o.neighbourhood, 2);
    std::vector<double> ref1(d.box_voxels() * 4, 0.0), ref2 = ref1;
    const double ll1 = em::reference_estep(d, m, cov, o.neighbourhood, false, ref1, &ref1);
    EXPECT_TRUE(kLogLik.ok(dev.estep(m, false), ll1));
    const double ll2 = em::reference_estep(d, m, cov, o.neighbourhood, true, ref1, &ref2);
    EXPECT_TRUE(kLogLik.ok(dev.estep(m, true), ll2));
    std::vector<float> post;
    std::vector<uint8_t> labels;
    dev.results(&post, &labels);
    double outliers = 0;
    for (int64_t v = 0; v < d.voxels; ++v)
      for (int k = 0; k < 4; ++k) {
        ASSERT_TRUE(kPosterior.ok(post[v * 4 + k], ref2[d.box_index[v] * 4 + k])) << v << " " << k;
        if (k == 3) outliers += post[v * 4 + k];
      }
    EXPECT_GT(outliers, 500);  // the blob (about 900 voxels) is mostly atypical already
    const em::Stats a = dev.statistics();
    const em::Stats b = em::reference_stats(d, 4, ref2, cov == Covariance::Diagonal);
    for (int k = 0; k < 4; ++k) {
      EXPECT_TRUE(kStat.ok(a.r[k], b.r[k])) << k;
      for (int c = 0; c < 3; ++c) EXPECT_TRUE(kStat.ok(a.rx[k * 3 + c], b.rx[k * 3 + c]));
    }
  }
}

// The blob comes out as its own class named lesion; a study without one gets no outlier
// class and the K classes asked for.
TEST(Outliers, BlobIsItsOwnClassAndNoBlobNoClass) {
  std::vector<uint8_t> truth;
  ClassifyOptions o;
  o.classes = 4;
  o.outliers.mode = OutlierMode::Auto;
  const Classification c = classify(*device(), patient(true, &truth), o);
  ASSERT_TRUE(c.outlier.kept);
  EXPECT_EQ(c.outlier.channel, 2);
  ASSERT_EQ(c.classes, 4);
  ASSERT_EQ(c.class_names.size(), 4u);
  EXPECT_EQ(c.class_names[3], "lesion");
  EXPECT_GT(dice_of(c.labels, 4, truth), 0.9);
  EXPECT_GT(c.model[3].mean[2], 100);  // the blob's FLAIR mean is 110

  const Classification clean = classify(*device(), patient(false), o);
  EXPECT_TRUE(clean.outlier.tried);
  EXPECT_FALSE(clean.outlier.kept);
  EXPECT_EQ(clean.classes, 4);
  EXPECT_TRUE(clean.class_names.empty());
  o.outliers.mode = OutlierMode::Off;
  const Classification off = classify(*device(), patient(true), o);
  EXPECT_FALSE(off.outlier.tried);
  EXPECT_TRUE(off.class_names.empty());
}

// The channel-subset ensemble with an outlier class (both modes): every subset holds the
// lesion channel (refit: and keeps a lesion class of its own), and the average keeps the blob
// as its lesion class.
TEST(Outliers, EnsembleSubsetsHoldTheLesionChannel) {
  std::vector<uint8_t> truth;
  const Study st = patient(true, &truth);
  for (EnsembleMode mode : {EnsembleMode::Marginal, EnsembleMode::Refit}) {
    SCOPED_TRACE(ensemble_name(mode));
    ClassifyOptions o;
    o.classes = 4;
    o.ensemble = mode;
    const Classification c = classify(*device(), st, o);
    ASSERT_TRUE(c.outlier.kept);
    ASSERT_EQ(c.classes, 4);
    EXPECT_EQ(c.class_names[3], "lesion");
    // Three channels, the best-separating and the lesion channel in every subset: 1 or 3 more.
    ASSERT_FALSE(c.ensemble.empty());
    for (const auto& m : c.ensemble) {
      EXPECT_NE(std::find(m.channels.begin(), m.channels.end(), 2), m.channels.end());
      EXPECT_TRUE(m.used) << m.skipped;
    }
    EXPECT_GT(dice_of(c.labels, 4, truth), 0.9);
    EXPECT_EQ(c.outlier.voxels,
              std::count(c.labels.bytes.begin(), c.labels.bytes.end(), uint8_t(4)));
  }
}

// --outliers and --lesion-channel on the command line: the report names the class, bad
// values and a missing lesion channel are one-line errors.
TEST(OutliersCli, OptionsReportAndErrors) {
  const std::string dir = std::string(VOXFUSE_TEST_TMP) + "/outliers_cli";
  std::filesystem::remove_all(dir);
  std::filesystem::create_directories(dir);
  const Study st = patient(true);
  const char* names[3] = {"a.nii.gz", "b.nii.gz", "c.nii.gz"};
  for (int c = 0; c < 3; ++c) write_nifti(dir + "/" + names[c], st.channels[c]);
  const std::string in = " classify a.nii.gz b.nii.gz c.nii.gz --classes 4";
  CliRun r = cli(dir, in + " --outliers on --lesion-channel 3 -o out");
  ASSERT_EQ(r.status, 0) << r.err;
  std::ifstream f(dir + "/out/report.json");
  const auto j = nlohmann::json::parse(f);
  EXPECT_EQ(j["options"]["outliers"], "on");
  EXPECT_EQ(j["class_names"][3], "lesion");
  EXPECT_EQ(j["outlier"]["kept"], true);
  EXPECT_EQ(j["outlier"]["channel"], 3);
  EXPECT_GT(j["outlier"]["voxels"].get<int>(), 700);
  EXPECT_TRUE(std::filesystem::exists(dir + "/out/prob_4.nii.gz"));

  r = cli(dir, in + " --outliers maybe -o bad1");
  EXPECT_NE(r.status, 0);
  EXPECT_NE(r.err.find("--outliers"), std::string::npos) << r.err;
  r = cli(dir, in + " --outliers on -o bad2");  // no channel named FLAIR / T2
  EXPECT_NE(r.status, 0);
  EXPECT_NE(r.err.find("--lesion-channel"), std::string::npos) << r.err;
  r = cli(dir, in + " --outliers on --lesion-channel 5 -o bad3");
  EXPECT_NE(r.status, 0);
  EXPECT_NE(r.err.find("lesion-channel 5"), std::string::npos) << r.err;
  EXPECT_FALSE(std::filesystem::exists(dir + "/bad2/report.json"));
  // auto on unnamed channels: the plain mixture, no outlier section.
  r = cli(dir, in + " --outliers auto -o plain");
  ASSERT_EQ(r.status, 0) << r.err;
  std::ifstream g(dir + "/plain/report.json");
  EXPECT_FALSE(nlohmann::json::parse(g).contains("outlier"));
}

namespace {

double lesion_dice(const Classification& c, const Volume& truth) {
  int64_t both = 0, a = 0, b = 0;
  for (int64_t i = 0; i < truth.voxels(); ++i) {
    const bool p = c.outlier.kept && std::lround(c.labels.value(i)) == c.classes;
    const bool t = truth.value(i) > 0.5;
    both += p && t;
    a += p;
    b += t;
  }
  return a + b ? 2.0 * double(both) / double(a + b) : 0.0;
}

}  // namespace

// The MS development patient with the defaults and --classes 4: the lesion class against
// the expert mask. Measured 0.417 (2-core AMD EPYC, PoCL 3.1); the floor sits below it.
TEST(OutliersRealData, MsPatientLesionClass) {
  VOXFUSE_REQUIRE_DATA("open_ms_patient26");
  const std::string b = data_root + "/open_ms_patient26/",
                    n = "_N4_noneck_reduced_winsor_regtoFLAIR_brain_N4_regtoMNI.nii.gz";
  const Study st = load_study({b + "T1" + n, b + "T2" + n, b + "FLAIR" + n, b + "T1POST" + n}, "");
  ClassifyOptions o;
  o.classes = 4;
  o.outliers.mode = OutlierMode::Auto;
  const Classification c = classify(*device(), st, o);
  EXPECT_EQ(c.outlier.channel, 2);
  ASSERT_TRUE(c.outlier.kept);
  const Volume gold =
      read_nifti(b + "GOLD_STANDARD_N4_noneck_reduced_winsor_regtoFLAIR_regtoMNI.nii.gz");
  EXPECT_GT(lesion_dice(c, gold), 0.38);
}

// A BRATS 2013 development patient (FLAIR + T1c in its brain mask), --classes 4: the lesion
// class against the whole tumour. Measured 0.522 (pat0005, same machine).
TEST(OutliersRealData, BratsTumourClass) {
  VOXFUSE_REQUIRE_DATA("brats2013_train/brats_2013_pat0005_1");
  const std::string b = data_root + "/brats2013_train/brats_2013_pat0005_1/";
  // The brain mask is int32 scaled by 2^-32: inside where > 0.5.
  Volume mask = read_nifti(b + "brainmask.nii.gz");
  std::vector<float> m(mask.voxels());
  for (int64_t i = 0; i < mask.voxels(); ++i) m[i] = mask.value(i) > 0.5 ? 1.0f : 0.0f;
  const std::string dir = std::string(VOXFUSE_TEST_TMP) + "/outliers_brats";
  std::filesystem::create_directories(dir);
  write_nifti(dir + "/mask.nii.gz", Volume::from_float(mask.grid, m));
  const Study st = load_study(
      {b + "Flair_subtrMeanDivStd.nii.gz", b + "T1c_subtrMeanDivStd.nii.gz"}, dir + "/mask.nii.gz");
  ClassifyOptions o;
  o.classes = 4;
  o.outliers.mode = OutlierMode::Auto;
  const Classification c = classify(*device(), st, o);
  ASSERT_TRUE(c.outlier.kept);
  EXPECT_GT(lesion_dice(c, read_nifti(b + "OTMultiClass.nii.gz")), 0.48);
}
