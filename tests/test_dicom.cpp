// DICOM input against an independent reader: tests/dicom_fixtures.py reads every series of
// the shared DICOM data with pydicom (Debian's python3-pydicom) and records dims, RAS affine
// and scaled values; voxfuse must find the same series with the same geometry (1e-3 mm) and
// values. The same script builds bad series from real slices (a missing slice, uneven
// spacing, gantry tilt, mixed orientations, a non-image object, secondary captures without
// geometry), which must be refused with one-line errors and a non-zero CLI exit status.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <fstream>
#include <iterator>
#include <map>
#include <nlohmann/json.hpp>

#include "cli_test_util.hpp"
#include "test_util.hpp"
#include "voxfuse/dicom.hpp"
#include "voxfuse/io.hpp"

using namespace voxfuse;

namespace {

using voxfuse::test::slurp;

// Runs the fixture script into dir; an empty json when Python or pydicom is missing.
nlohmann::json make_fixtures(const std::string& data, const std::string& dir,
                             const std::string& parts) {
  if (std::system("/usr/bin/python3 -c 'import pydicom, numpy' > /dev/null 2>&1") != 0) return {};
  const std::string script = std::string(VOXFUSE_SOURCE_DIR) + "/tests/dicom_fixtures.py";
  const std::string cmd = "/usr/bin/python3 " + script + " " + data + " " + dir + " " + parts +
                          " > " + dir + "/log 2>&1";
  if (std::system(cmd.c_str()) != 0) {
    ADD_FAILURE() << "dicom_fixtures.py failed:\n" << slurp(dir + "/log");
    return {};
  }
  std::ifstream in(dir + "/manifest.json");
  return nlohmann::json::parse(in);
}

using Outcome = voxfuse::test::CliOutcome;
using voxfuse::test::run_cli;

const DicomSeries* find_series(const std::vector<DicomSeries>& all, const nlohmann::json& e) {
  for (const auto& s : all) {
    if (s.uid == e["uid"].get<std::string>() && s.image_type == e["image_type"] &&
        std::fabs(s.echo_time - e["echo_time"].get<double>()) < 1e-6)
      return &s;
  }
  return nullptr;
}

}  // namespace

#define VOXFUSE_REQUIRE_FIXTURES(m, parts)                                        \
  VOXFUSE_REQUIRE_DATA("dicom");                                                  \
  const std::string dir = test::scratch_dir();                                    \
  const nlohmann::json m = make_fixtures(data_root + "/dicom", dir, parts);       \
  if (m.is_null()) {                                                              \
    if (::testing::Test::HasFailure()) return;                                    \
    GTEST_SKIP() << "/usr/bin/python3 with pydicom and numpy not found (Debian: " \
                    "python3-pydicom)";                                           \
  }

TEST(DicomData, EverySeriesReadsAsPydicomReadsIt) {
  VOXFUSE_REQUIRE_FIXTURES(m, "series");
  ASSERT_EQ(m["series"].size(), 13u) << "the data's 13 volumes (3 folders)";
  std::map<std::string, std::vector<DicomSeries>> scans;
  size_t listed = 0;
  for (const std::string root : {"dcm_qa_ct/In", "dcm_qa_xa30i/In", "dcm_qa_xa30/In"}) {
    scans[root] = scan_dicom({data_root + "/dicom/" + root});
    listed += scans[root].size();
  }
  EXPECT_EQ(listed, m["series"].size()) << "voxfuse finds as many volumes as pydicom";
  for (const auto& e : m["series"]) {
    const std::string root = e["root"];
    const DicomSeries* s = find_series(scans[root], e);
    SCOPED_TRACE(root + " " + e["uid"].get<std::string>() + " " +
                 e["image_type"].get<std::string>());
    ASSERT_NE(s, nullptr) << "series not found by voxfuse";
    ASSERT_TRUE(s->problem.empty()) << s->problem;
    Volume v;
    ASSERT_NO_THROW(v = read_dicom_series(*s));
    for (int a = 0; a < 3; ++a) ASSERT_EQ(v.grid.dims[a], e["dims"][a].get<int64_t>()) << a;
    // Affine within 1e-3 mm (a single slice has no measured step: its column is skipped).
    double worst = 0;
    for (int i = 0; i < 12; ++i) {
      if (i % 4 == 2 && v.grid.dims[2] == 1) continue;
      worst = std::max(worst, std::fabs(v.grid.affine[i] - e["affine"][i].get<double>()));
    }
    EXPECT_LE(worst, 1e-3) << "affine differs from pydicom's";
    // Values: pydicom's stored * slope + intercept in float32 against voxfuse's value().
    const std::string raw = slurp(dir + "/" + e["values"].get<std::string>());
    ASSERT_EQ(int64_t(raw.size()), v.voxels() * 4);
    int64_t mismatches = 0, first = -1;
    for (int64_t i = 0; i < v.voxels(); ++i) {
      float want;
      std::memcpy(&want, raw.data() + 4 * i, 4);
      if (!(std::fabs(v.value(i) - want) <= 1e-6f * std::fabs(want))) {
        if (first < 0) first = i;
        ++mismatches;
      }
    }
    EXPECT_EQ(mismatches, 0) << "first at voxel " << first;
    std::printf(
        "[dicom] %s series %s: %lldx%lldx%lld, %s; max affine difference %.3g mm, %lld "
        "voxel mismatches\n",
        root.c_str(), s->id.c_str(), (long long)v.grid.dims[0], (long long)v.grid.dims[1],
        (long long)v.grid.dims[2], s->orientation.c_str(), worst, (long long)mismatches);
  }
}

TEST(DicomData, RefusalsAreOneLineErrorsAndTheCliExitsNonZero) {
  VOXFUSE_REQUIRE_FIXTURES(m, "bad");
  ASSERT_EQ(m["bad"].size(), 7u);
  for (const auto& b : m["bad"]) {
    const std::string path = b["path"], piece = b["error"];
    SCOPED_TRACE(path);
    const std::string msg = test::error_of([&] { read_volume(path); });
    EXPECT_NE(msg.find(piece), std::string::npos) << msg;
    EXPECT_NE(msg.find(path), std::string::npos) << "the message names the folder: " << msg;
    EXPECT_EQ(msg.find('\n'), std::string::npos) << msg;
    const Outcome r = run_cli(dir, "info '" + path + "'");
    EXPECT_NE(r.status, 0) << r.out << r.err;
    const std::string last = r.err.substr(r.err.rfind("voxfuse: error: ") + 1);
    EXPECT_NE(r.err.find("voxfuse: error: "), std::string::npos) << r.err;
    EXPECT_NE(last.find(piece), std::string::npos) << r.err;
    EXPECT_EQ(std::count(last.begin(), last.end(), '\n'), 1) << "one line: " << r.err;
  }
  // The untouched series the bad ones were made from reads: the checks are not too strict.
  EXPECT_NO_THROW(read_volume(data_root + "/dicom/dcm_qa_xa30i/In/9001_gre_field_mapping"));
}

// dcm2niix's volume n against voxfuse's v: n's voxel (i,j,k) is v's voxel P (i,j,k) for a
// signed permutation P with offsets; the largest world difference through P (mm) and the
// voxels whose values differ or fall outside v.
struct PermutationMatch {
  double worst = 0;
  int64_t mismatches = 0, outside = 0;
};
PermutationMatch match_through_permutation(const Volume& v, const Volume& n) {
  // P = inverse(voxfuse affine) * dcm2niix affine, rounded to a signed permutation.
  const Affine& a = v.grid.affine;
  const double det = a[0] * (a[5] * a[10] - a[6] * a[9]) - a[1] * (a[4] * a[10] - a[6] * a[8]) +
                     a[2] * (a[4] * a[9] - a[5] * a[8]);
  double inv[3][3];
  for (int r = 0; r < 3; ++r)
    for (int c = 0; c < 3; ++c) {
      const int r1 = (c + 1) % 3, r2 = (c + 2) % 3, c1 = (r + 1) % 3, c2 = (r + 2) % 3;
      inv[r][c] = (a[4 * r1 + c1] * a[4 * r2 + c2] - a[4 * r1 + c2] * a[4 * r2 + c1]) / det;
    }
  const Affine& d = n.grid.affine;
  int P[3][4];
  for (int r = 0; r < 3; ++r)
    for (int c = 0; c < 4; ++c) {
      double x = 0;
      for (int k = 0; k < 3; ++k) x += inv[r][k] * (d[4 * k + c] - (c == 3 ? a[4 * k + 3] : 0));
      P[r][c] = int(std::lround(x));
    }
  // The same world positions: voxfuse's affine through P against dcm2niix's.
  double worst = 0;
  for (int r = 0; r < 3; ++r)
    for (int c = 0; c < 4; ++c) {
      if (c == 2 && v.grid.dims[2] == 1) continue;  // one slice: no measured step
      double x = c == 3 ? a[4 * r + 3] : 0;
      for (int k = 0; k < 3; ++k) x += a[4 * r + k] * P[k][c];
      worst = std::max(worst, std::fabs(x - d[4 * r + c]));
    }
  int64_t mismatches = 0, outside = 0;
  const auto& nd = n.grid.dims;
  for (int64_t k = 0; k < nd[2]; ++k)
    for (int64_t j = 0; j < nd[1]; ++j)
      for (int64_t i = 0; i < nd[0]; ++i) {
        int64_t q[3];
        for (int r = 0; r < 3; ++r) q[r] = P[r][0] * i + P[r][1] * j + P[r][2] * k + P[r][3];
        if (v.grid.dims[2] == 1) q[2] = 0;
        bool in = true;
        for (int r = 0; r < 3; ++r) in = in && q[r] >= 0 && q[r] < v.grid.dims[r];
        if (!in) {
          ++outside;
          continue;
        }
        const float want = n.value(n.grid.index(i, j, k));
        const float got = v.value(v.grid.index(q[0], q[1], q[2]));
        const double tol = 1.2e-7 * (32768 * std::fabs(n.scl_slope) + std::fabs(n.scl_inter)) +
                           1e-5 * std::max(1.0f, std::fabs(want));
        mismatches += !(std::fabs(got - want) <= tol);
      }
  return {worst, mismatches, outside};
}

// dcm2niix sorts, flips (rows bottom-up) and builds its affine its own way: its voxel (i,j,k)
// must be voxfuse's voxel P (i,j,k) for a signed permutation P with offsets, at the same
// world position and with the same value. Tolerances: dcm2niix takes the slice step of
// classic files from the first two positions (written to 1e-3 or 1e-4 mm) and extrapolates,
// so its far slices may drift by about 1e-4 mm per slice from the positions the files give
// (voxfuse measures first to last); it stores scl_slope / scl_inter as float32, so scaled
// values may differ by their float32 rounding times the int16 range.
TEST(DicomData, EverySeriesMatchesDcm2niixThroughAVoxelPermutation) {
  VOXFUSE_REQUIRE_FIXTURES(m, "dcm2niix");
  if (m["dcm2niix"].empty()) GTEST_SKIP() << "dcm2niix not found (Debian: dcm2niix)";
  size_t compared = 0;
  for (const std::string root : {"dcm_qa_ct/In", "dcm_qa_xa30i/In", "dcm_qa_xa30/In"}) {
    for (const DicomSeries& s : scan_dicom({data_root + "/dicom/" + root})) {
      SCOPED_TRACE(root + " series " + s.id);
      const Volume v = read_dicom_series(s);
      std::vector<Volume> match;
      for (const auto& e : m["dcm2niix"]) {
        if (e["root"] != root || e["series_number"] != s.number ||
            std::fabs(e["echo_time"].get<double>() - s.echo_time) > 1e-3)
          continue;
        Volume n;
        try {
          n = read_nifti(e["nii"].get<std::string>());
        } catch (const Error&) {
          continue;  // an RGB conversion of the secondary captures
        }
        if (n.voxels() == v.voxels()) match.push_back(std::move(n));
      }
      ASSERT_EQ(match.size(), 1u) << "dcm2niix conversions of this series";
      const Volume& n = match[0];
      const auto [worst, mismatches, outside] = match_through_permutation(v, n);
      const double tolerance = 1e-3 + 2e-4 * double(v.grid.dims[2] - 1);
      EXPECT_LE(worst, tolerance) << "world positions differ from dcm2niix's";
      EXPECT_EQ(outside, 0);
      EXPECT_EQ(mismatches, 0);
      ++compared;
      std::printf("[dcm2niix] %s series %s: max world difference %.3g mm, %lld voxel mismatches\n",
                  root.c_str(), s.id.c_str(), worst, (long long)mismatches);
    }
  }
  EXPECT_EQ(compared, 13u);
}

// `voxfuse convert` writes each series of an exam as NIfTI with voxfuse's geometry and
// voxels, which lines up with dcm2niix's conversion as above.
TEST(DicomData, ConvertWritesSeriesAsNiftiLikeDcm2niix) {
  VOXFUSE_REQUIRE_FIXTURES(m, "dcm2niix");
  if (m["dcm2niix"].empty()) GTEST_SKIP() << "dcm2niix not found (Debian: dcm2niix)";
  const std::string root = "dcm_qa_xa30/In", exam = data_root + "/dicom/" + root;
  size_t compared = 0;
  for (const DicomSeries& s : scan_dicom({exam})) {
    SCOPED_TRACE("series " + s.id);
    const std::string out = dir + "/series_" + s.id + ".nii.gz";
    const Outcome r = run_cli(dir, "-q convert '" + exam + "#" + s.id + "' -o " + out);
    ASSERT_EQ(r.status, 0) << r.err;
    const Volume c = read_nifti(out), v = read_dicom_series(s);
    EXPECT_LE(grid_difference(c.grid, v.grid), 1e-4);
    EXPECT_EQ(c.type, v.type);
    EXPECT_TRUE(c.bytes == v.bytes) << "voxels differ";
    for (const auto& e : m["dcm2niix"]) {
      if (e["root"] != root || e["series_number"] != s.number ||
          std::fabs(e["echo_time"].get<double>() - s.echo_time) > 1e-3)
        continue;
      const Volume n = read_nifti(e["nii"].get<std::string>());
      if (n.voxels() != c.voxels()) continue;
      const auto [worst, mismatches, outside] = match_through_permutation(c, n);
      EXPECT_LE(worst, 1e-3 + 2e-4 * double(c.grid.dims[2] - 1));
      EXPECT_EQ(mismatches + outside, 0);
      ++compared;
    }
  }
  EXPECT_EQ(compared, 6u) << "every volume of the exam";
  const Outcome bad = run_cli(dir, "-q convert '" + exam + "#5' -o " + dir + "/t1.png");
  EXPECT_NE(bad.status, 0);
  EXPECT_NE(bad.err.find("t1.png: convert writes .nii or .nii.gz"), std::string::npos) << bad.err;
  EXPECT_FALSE(std::filesystem::exists(dir + "/t1.png"));
}

// Slices with their own Rescale Slope / Intercept, files in shuffled order: sorted by
// position and scaled slice by slice into float32.
TEST(DicomData, PerSliceRescaleIsAppliedIntoFloat) {
  VOXFUSE_REQUIRE_FIXTURES(m, "rescaled");
  ASSERT_EQ(m["rescaled"].size(), 1u);
  const auto& e = m["rescaled"][0];
  const Volume v = read_volume(e["path"].get<std::string>());
  EXPECT_EQ(v.type, DataType::F32);
  const std::string raw = slurp(dir + "/" + e["values"].get<std::string>());
  ASSERT_EQ(int64_t(raw.size()), v.voxels() * 4);
  int64_t mismatches = 0;
  for (int64_t i = 0; i < v.voxels(); ++i) {
    float want;
    std::memcpy(&want, raw.data() + 4 * i, 4);
    mismatches += !(std::fabs(v.value(i) - want) <= 1e-6f * std::fabs(want));
  }
  EXPECT_EQ(mismatches, 0);
  const Volume plain = read_volume(data_root + "/dicom/dcm_qa_xa30i/In/9001_gre_field_mapping");
  EXPECT_EQ(grid_difference(v.grid, plain.grid), 0.0);
}

// JPEG lossless, JPEG-LS, JPEG 2000 (lossless) and RLE copies (written by gdcmconv) decode to
// the uncompressed series' voxels.
TEST(DicomData, CompressedTransferSyntaxesDecodeToTheSameVoxels) {
  VOXFUSE_REQUIRE_FIXTURES(m, "compressed");
  if (m["compressed"].empty()) GTEST_SKIP() << "gdcmconv not found (Debian: libgdcm-tools)";
  const Volume plain = read_volume(data_root + "/dicom/dcm_qa_xa30i/In/9001_gre_field_mapping");
  ASSERT_EQ(m["compressed"].size(), 4u);
  for (const auto& c : m["compressed"]) {
    SCOPED_TRACE(c["name"].get<std::string>());
    EXPECT_TRUE(c["compressed"].get<bool>()) << "pydicom reads the copy as compressed";
    const Volume v = read_volume(c["path"].get<std::string>());
    EXPECT_EQ(grid_difference(v.grid, plain.grid), 0.0);
    EXPECT_EQ(v.type, plain.type);
    EXPECT_TRUE(v.bytes == plain.bytes) << "decoded voxels differ";
  }
}

TEST(DicomData, InfoListsSeriesAndPathHashIdPicksOne) {
  VOXFUSE_REQUIRE_DATA("dicom");
  const std::string dir = test::scratch_dir();
  const std::string exam = data_root + "/dicom/dcm_qa_xa30/In";
  // Enhanced multi-frame: series 8 holds two echoes, listed as 8.1 and 8.2.
  const Outcome r = run_cli(dir, "info '" + exam + "'");
  EXPECT_EQ(r.status, 0) << r.err;
  EXPECT_NE(r.out.find("6 DICOM series"), std::string::npos) << r.out;
  for (const char* want :
       {"#5 ", "#8.1 ", "#8.2 ", "#9 ", "#27 ", "#28 ", "MR, anat-T1w_acq-tfl", "TE 10 ms",
        "TE 12.46 ms", "128 x 128 x 96, 2 x 2 x 2 mm, sagittal", "oblique",
        "frame    1.3.12.2.1107.5.2.43.67093.2.20220711120427197.0.0.0"})
    EXPECT_NE(r.out.find(want), std::string::npos) << want << " not in:\n" << r.out;
  const std::string many = test::error_of([&] { read_volume(exam); });
  EXPECT_NE(many.find("holds 6 volumes"), std::string::npos) << many;
  EXPECT_NE(test::error_of([&] { read_volume(exam + "/8_gre_field_mapping"); }).find("8.1, 8.2"),
            std::string::npos);
  // By id, by SeriesNumber where it names one volume, and by SeriesInstanceUID.
  const Volume e2 = read_volume(exam + "#8.2");
  EXPECT_EQ(e2.grid.dims[2], 33);
  const Volume t1 = read_volume(exam + "#5");
  const auto all = scan_dicom({exam});
  EXPECT_EQ(read_volume(exam + "#" + all[0].uid).bytes, t1.bytes);
  EXPECT_NE(test::error_of([&] { read_volume(exam + "#77"); }).find("no series 77"),
            std::string::npos);
  // The two echoes share a grid but not their voxels.
  const Volume e1 = read_volume(exam + "#8.1");
  EXPECT_EQ(grid_difference(e1.grid, e2.grid), 0.0);
  EXPECT_NE(e1.bytes, e2.bytes);
  // The classic exam's perfusion folder also holds RGB secondary captures without geometry:
  // skipped with a warning, the MR images read.
  const Outcome asl =
      run_cli(dir, "info '" + data_root + "/dicom/dcm_qa_xa30i/In/20001_asl_2d_tra'");
  EXPECT_EQ(asl.status, 0) << asl.err;
  EXPECT_NE(asl.err.find("12 image(s) without geometry skipped"), std::string::npos) << asl.err;
  EXPECT_NE(asl.out.find("64 x 64 x 12"), std::string::npos) << asl.out;
}

TEST(DicomData, DicomdirReadsTheSeriesItNames) {
  VOXFUSE_REQUIRE_DATA("dicom");
  const std::string ct = data_root + "/dicom/dcm_qa_ct/In/Philips/S21570/S2010";
  // Philips stores the file ids relative to the folder two levels up.
  const Volume by_dir = read_volume(ct + "/DIRFILE");
  const Volume folder = read_volume(ct);
  EXPECT_EQ(by_dir.grid.dims, (std::array<int64_t, 3>{512, 512, 28}));
  EXPECT_EQ(by_dir.bytes, folder.bytes);
  EXPECT_EQ(grid_difference(by_dir.grid, folder.grid), 0.0);
  // CT: Rescale Intercept -1024 kept as the volume's scaling; air about -1000 HU.
  EXPECT_EQ(folder.scl_inter, -1024);
  EXPECT_LT(folder.range()[0], -900);
  // Axial, 5 mm slices, increasing superior: the affine's slice column points up (+S).
  EXPECT_NEAR(folder.grid.spacing[2], 5.0, 1e-3);
  EXPECT_GT(folder.grid.affine[10], 4.9);
}

TEST(Dicom, NotDicomIsAOneLineErrorNotACrash) {
  const std::string dir = test::scratch_dir();
  std::ofstream(dir + "/notes.txt") << "not an image\n";
  std::ofstream(dir + "/broken.dcm") << std::string(128, '\0') << "DICM" << std::string(7, '\x02');
  const std::string empty = test::error_of([&] { read_volume(dir + "/notes_only"); });
  EXPECT_NE(empty.find("no such file"), std::string::npos) << empty;
  const std::string broken = test::error_of([&] { read_volume(dir + "/broken.dcm"); });
  EXPECT_NE(broken.find(dir + "/broken.dcm: not a readable DICOM file"), std::string::npos)
      << broken;
  // In a folder the broken file is skipped with a warning; no image series remains.
  const std::string folder = test::error_of([&] { read_volume(dir); });
  EXPECT_NE(folder.find("no image series"), std::string::npos) << folder;
  EXPECT_EQ(folder.find('\n'), std::string::npos) << folder;
}

// classify and render take DICOM series like NIfTI files; the outputs carry the series' grid.
TEST(DicomData, ClassifyAndRenderTakeSeries) {
  VOXFUSE_REQUIRE_DATA("dicom");
  const std::string dir = test::scratch_dir();
  const std::string exam = data_root + "/dicom/dcm_qa_xa30i/In";
  const Outcome c = run_cli(dir, "-q classify '" + exam + "/9001_gre_field_mapping' '" + exam +
                                     "#9002' -k 3 -o " + dir + "/cls");
  ASSERT_EQ(c.status, 0) << c.err;
  const Volume labels = read_volume(dir + "/cls/labels.nii.gz");
  const Volume echo1 = read_volume(exam + "#9001");
  EXPECT_LE(grid_difference(labels.grid, echo1.grid), 1e-4) << "labels on the series' grid";
  const Outcome r = run_cli(dir, "-q render '" + data_root +
                                     "/dicom/dcm_qa_xa30/In#5' --size 64 64 -o " + dir + "/t1.png");
  ASSERT_EQ(r.status, 0) << r.err;
  const Image img = read_image(dir + "/t1.png");
  EXPECT_EQ(img.width, 64);
  float brightest = 0;
  for (size_t i = 0; i < img.rgba.size(); i += 4) brightest = std::max(brightest, img.rgba[i]);
  EXPECT_GT(brightest, 0.1f) << "the T1 shows up";
}

// A file cut anywhere (a copy interrupted, a download stopped) is a one-line error naming
// it, never an abort inside GDCM (whose Debian build asserts on a short stream) and never a
// volume read from a short pixel buffer.
TEST(DicomData, TruncatedFilesAreOneLineErrors) {
  VOXFUSE_REQUIRE_DATA("dicom");
  const std::string dir = test::scratch_dir();
  const std::string classic =
      data_root +
      "/dicom/dcm_qa_xa30i/In/9001_gre_field_mapping/"
      "9001001_1.3.12.2.1107.5.2.43.67093.30000023011319484937100003448.dcm";
  const std::string enhanced = data_root +
                               "/dicom/dcm_qa_xa30/In/9_gre_field_mapping/"
                               "0001_1.3.12.2.1107.5.2.43.67093.2022071112105958125005113.dcm";
  for (const std::string& src : {classic, enhanced}) {
    const std::string bytes = slurp(src);
    ASSERT_GT(bytes.size(), 10000u);
    for (size_t n : {size_t(132), size_t(140), size_t(200), size_t(500), size_t(1000), size_t(3000),
                     size_t(10000), bytes.size() / 2, bytes.size() - 100, bytes.size() - 1}) {
      const std::string cut = dir + "/cut_" + std::to_string(n) + ".dcm";
      std::ofstream(cut, std::ios::binary).write(bytes.data(), std::streamsize(n));
      SCOPED_TRACE(cut);
      const std::string msg = test::error_of([&] { read_volume(cut); });
      EXPECT_EQ(msg.rfind(cut + ": not a readable DICOM file", 0), 0u) << msg;
      EXPECT_EQ(msg.find('\n'), std::string::npos) << msg;
    }
  }
}

// A list of files, in any order, is one series like the folder holding them.
TEST(DicomData, AFileListFormsItsSeries) {
  VOXFUSE_REQUIRE_DATA("dicom");
  const std::string dir = test::scratch_dir();
  const std::string folder = data_root + "/dicom/dcm_qa_xa30i/In/9001_gre_field_mapping";
  std::vector<std::string> files;
  for (const auto& e : std::filesystem::directory_iterator(folder))
    files.push_back(e.path().string());
  std::sort(files.rbegin(), files.rend());  // reversed name order: position must decide
  ASSERT_EQ(files.size(), 33u);
  const auto list = scan_dicom(files);
  ASSERT_EQ(list.size(), 1u);
  const Volume a = read_dicom_series(list[0]), b = read_volume(folder);
  EXPECT_EQ(a.bytes, b.bytes);
  EXPECT_EQ(grid_difference(a.grid, b.grid), 0.0);
  std::string args = "info";
  for (size_t k = 0; k < 5; ++k) args += " '" + files[k] + "'";
  const Outcome r = run_cli(dir, args);
  EXPECT_EQ(r.status, 0) << r.err;
  EXPECT_NE(r.out.find("5 DICOM files: 1 DICOM series"), std::string::npos) << r.out;
  EXPECT_NE(r.out.find("64 x 64 x 5"), std::string::npos) << r.out;
}

// The fuzz seeds, with inputs that once aborted inside GDCM: each reads or is a one-line
// error (an abort would end this test binary).
// fuzz_dicom's out-of-memory input: DICM at byte 128, but the first element is (F702,00FF), not
// the file meta group. GDCM read it another way than the structure check and allocated a
// declared value length; the check now refuses it before GDCM reads it.
TEST(Dicom, PreambleWithoutFileMetaGroupIsRefused) {
  const std::string f =
      std::string(VOXFUSE_SOURCE_DIR) + "/tests/fuzz/seeds/fuzz_dicom/no_meta_group_oom.dcm";
  const std::string msg = test::error_of([&] { read_volume(f); });
  EXPECT_NE(msg.find("no file meta information at byte 132"), std::string::npos) << msg;
  EXPECT_NE(msg.find("no_meta_group_oom.dcm"), std::string::npos) << msg;
}

TEST(Dicom, FuzzSeedsReadOrFailCleanly) {
  const std::string seeds = std::string(VOXFUSE_SOURCE_DIR) + "/tests/fuzz/seeds/fuzz_dicom";
  int files = 0;
  for (const auto& e : std::filesystem::directory_iterator(seeds)) {
    SCOPED_TRACE(e.path().string());
    ++files;
    const std::string msg = test::error_of([&] { read_volume(e.path().string()); });
    EXPECT_EQ(msg.find("wrong exception type"), std::string::npos) << msg;
    EXPECT_EQ(msg.find('\n'), std::string::npos) << msg;
  }
  EXPECT_GE(files, 3);
}
