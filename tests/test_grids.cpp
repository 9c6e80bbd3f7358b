// Tests for studies on their own grids: the world-frame and overlap checks and their
// messages, identical grids staying one grid, naming volumes, real DICOM series of one exam.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <sstream>

#include "cli_test_util.hpp"
#include "grid_test_util.hpp"
#include "test_util.hpp"
#include "voxfuse/affine.hpp"
#include "voxfuse/classify.hpp"
#include "voxfuse/errors.hpp"
#include "voxfuse/grids.hpp"
#include "voxfuse/io.hpp"
#include "voxfuse/scene.hpp"

using namespace voxfuse;
using voxfuse::test::centred;
using voxfuse::test::error_of;
using voxfuse::test::grid_of;
using voxfuse::test::ramp;
using voxfuse::test::sample;

namespace {

// Grid g turned by `deg` degrees about z and moved by t (mm).
Grid turned(Grid g, double deg, std::array<double, 3> t) {
  const double c = std::cos(deg * M_PI / 180), s = std::sin(deg * M_PI / 180);
  const Affine rot = {c, -s, 0, t[0], s, c, 0, t[1], 0, 0, 1, t[2], 0, 0, 0, 1};
  g.affine = affine_multiply(rot, g.affine);
  return g;
}

}  // namespace

TEST(Grids, SameFrameAndOverlapAccepted) {
  const Grid g = grid_of({4, 3, 2}, {1, 1, 1});
  const Volume a = ramp(g, 0, "a.nii");
  const Volume b = ramp(turned(grid_of({3, 3, 3}, {0.5, 0.5, 0.5}), 30, {1, 0, 0}), 0, "b.nii");
  // make_study keeps refusing other grids.
  EXPECT_NE(error_of([&] {
              make_study({a, b}, {});
            }).find("b.nii: not aligned with a.nii"),
            std::string::npos);
  const Study s = make_study_on_grids({a, b}, {}, std::nullopt, {});
  EXPECT_TRUE(on_own_grids(s));
  EXPECT_EQ(s.names, (std::vector<std::string>{"a", "b"}));
  EXPECT_EQ(s.grid.dims, g.dims);            // channel 0's grid
  EXPECT_EQ(s.channels[1].grid.dims[0], 3);  // b keeps its own
  EXPECT_NE(error_of([&] { s.interleaved(); }).find("b.nii: lies on its own grid"),
            std::string::npos);
  EXPECT_NE(error_of([&] { s.mask_bytes(); }).find("own grid"), std::string::npos);
  // Identical grids are make_study's study.
  const Volume c = ramp(g, 5, "c.nii");
  const Study same = make_study_on_grids({a, c}, {}, std::nullopt, {});
  EXPECT_FALSE(on_own_grids(same));
  EXPECT_EQ(same.interleaved(), make_study({a, c}, {}).interleaved());
}

TEST(Grids, OtherFrameOrNoOverlapRefused) {
  const Grid g = grid_of({4, 3, 2}, {1, 1, 1});
  const Volume a = ramp(g, 0, "a.nii");
  Volume mni = ramp(grid_of({2, 2, 2}, {1, 1, 1}), 0, "mni.nii");
  mni.grid.sform_code = 4;
  EXPECT_EQ(error_of([&] {
              make_study_on_grids({a, mni}, {}, std::nullopt, {});
            }),
            "mni.nii: not in the world frame of a.nii (MNI vs scanner); --same-frame if they "
            "are");
  Volume unknown = mni;
  unknown.source = "u.nii";
  unknown.grid.sform_code = unknown.grid.qform_code = 0;
  EXPECT_NE(error_of([&] {
              make_study_on_grids({a, unknown}, {}, std::nullopt, {});
            }).find("(unknown vs scanner)"),
            std::string::npos);
  GridOptions vouched;
  vouched.same_frame = true;
  EXPECT_NO_THROW(make_study_on_grids({a, mni}, {}, std::nullopt, vouched));
  // DICOM frames of reference are compared as UIDs when both are known.
  Volume d1 = ramp(g, 0, "d1"), d2 = ramp(grid_of({2, 2, 1}, {1, 1, 1}), 0, "d2");
  EXPECT_EQ(error_of([&] {
              make_study_on_grids({d1, d2}, {}, std::nullopt, {}, {"1.2.3", "1.2.4"});
            }),
            "d2: not in the world frame of d1 (frame of reference 1.2.4 vs frame of reference "
            "1.2.3); --same-frame if they are");
  EXPECT_NO_THROW(make_study_on_grids({d1, d2}, {}, std::nullopt, {}, {"1.2.3", "1.2.3"}));
  EXPECT_NO_THROW(make_study_on_grids({d1, d2}, {}, std::nullopt, {}, {"1.2.3", ""}));
  // Far away: no overlap; a mask on its own grid is checked the same way.
  const Volume far = ramp(turned(g, 0, {0, 0, 50}), 0, "far.nii");
  EXPECT_EQ(error_of([&] {
              make_study_on_grids({a, far}, {}, std::nullopt, {});
            }),
            "far.nii: does not overlap a.nii in the world (boxes -0.5,-0.5,49.5 to 3.5,2.5,51.5 "
            "and -0.5,-0.5,-0.5 to 3.5,2.5,1.5 mm)");
  Volume far_mask = far;
  far_mask.source = "m.nii";
  EXPECT_NE(
      error_of([&] { make_study_on_grids({a}, {}, far_mask, {}); }).find("m.nii: does not overlap"),
      std::string::npos);
  // A singular affine, and bytes that do not fill the grid.
  Volume flat = ramp(grid_of({2, 2, 2}, {1, 1, 1}), 0, "flat.nii");
  flat.grid.affine[10] = 0;
  EXPECT_NE(error_of([&] {
              make_study_on_grids({a, flat}, {}, std::nullopt, {});
            }).find("flat.nii: its voxel-to-world affine"),
            std::string::npos);
  Volume short_one = ramp(grid_of({2, 2, 2}, {1, 1, 1}), 0, "short.nii");
  short_one.bytes.resize(3);
  EXPECT_NE(error_of([&] {
              make_study_on_grids({a, short_one}, {}, std::nullopt, {});
            }).find("short.nii: holds 3 bytes"),
            std::string::npos);
}

TEST(Grids, FindVolumeByFileNameOrNumber) {
  const Grid g = grid_of({2, 2, 2}, {1, 1, 1});
  const Study s = make_study({ramp(g, 0, "dir/t1.nii"), ramp(g, 0, "dir/t2.nii")}, {"t1", "t2"},
                             ramp(g, 0, "m.nii"));
  EXPECT_EQ(find_volume(s, "dir/t2.nii", "--grid"), 1);
  EXPECT_EQ(find_volume(s, "t1", "--grid"), 0);
  EXPECT_EQ(find_volume(s, "2", "--grid"), 1);
  EXPECT_EQ(find_volume(s, "mask", "--grid"), -1);
  EXPECT_EQ(error_of([&] { find_volume(s, "3", "--grid"); }),
            "--grid: no volume \"3\" in the study (t1, t2, a 1-based number, or mask)");
}

// The sagittal 3D T1 and an oblique field map of one exam share a frame of reference: one
// study on their own grids, which make_study refuses; a series of another exam does not join.
TEST(GridsData, DicomSeriesOfOneExamJoinAnotherExamRefused) {
  VOXFUSE_REQUIRE_DATA("dicom/dcm_qa_xa30/In");
  const std::string exam = data_root + "/dicom/dcm_qa_xa30/In";
  const Study s = load_study_on_grids({exam + "#5", exam + "#9"}, "", {}, {});
  EXPECT_TRUE(on_own_grids(s));
  EXPECT_NE(s.channels[0].grid.dims, s.channels[1].grid.dims);
  EXPECT_NE(error_of([&] {
              load_study({exam + "#5", exam + "#9"});
            }).find("not aligned"),
            std::string::npos);
  const std::string other = data_root + "/dicom/dcm_qa_xa30i/In#9001";
  const std::string msg = error_of([&] { load_study_on_grids({exam + "#5", other}, "", {}, {}); });
  EXPECT_NE(msg.find(other + ": not in the world frame of " + exam + "#5 (frame of reference "),
            std::string::npos)
      << msg;
  GridOptions vouched;
  vouched.same_frame = true;
  EXPECT_NO_THROW(load_study_on_grids({exam + "#5", other}, "", {}, vouched));
}

namespace {

Volume ball_mask(const Grid& g, double radius) {
  std::vector<float> v(size_t(g.voxels()));
  for (int64_t z = 0; z < g.dims[2]; ++z)
    for (int64_t y = 0; y < g.dims[1]; ++y)
      for (int64_t x = 0; x < g.dims[0]; ++x) {
        const auto w = g.world(double(x), double(y), double(z));
        v[size_t(g.index(x, y, z))] = w[0] * w[0] + w[1] * w[1] + w[2] * w[2] < radius * radius;
      }
  Volume m = Volume::from_float_as(g, v, DataType::U8);
  m.source = "mask";
  return m;
}

// Mean over classes of the Dice of labels a and b (same class numbers).
double mean_dice(const Volume& a, const Volume& b, int classes) {
  double sum = 0;
  for (int k = 1; k <= classes; ++k) {
    int64_t na = 0, nb = 0, both = 0;
    for (size_t i = 0; i < a.bytes.size(); ++i) {
      na += a.bytes[i] == k, nb += b.bytes[i] == k, both += a.bytes[i] == k && b.bytes[i] == k;
    }
    sum += na + nb ? 2.0 * double(both) / double(na + nb) : 1.0;
  }
  return sum / classes;
}

}  // namespace

// The same object sampled on a turned, finer grid for its second channel: classified on the
// first channel's grid it matches the study sampled on that grid alone.
TEST(GridsClassify, RotatedRescaledChannelsMatchSingleGridWithinDice099) {
  const Grid ref = centred({44, 44, 44}, {1, 1, 1}, 0);
  const Grid fine = centred({64, 64, 56}, {0.8, 0.8, 0.9}, 20);
  const Grid coarse = centred({40, 40, 36}, {1.2, 1.2, 1.3}, -12);
  const Volume mask = ball_mask(ref, 20);
  const Study single = make_study({sample(ref, 0, "a"), sample(ref, 1, "b")}, {}, mask);
  auto device = Device::open();
  ClassifyOptions o;
  o.classes = 3;
  const Classification want = classify(*device, single, o);
  for (const Grid& other : {fine, coarse}) {
    const Study own =
        make_study_on_grids({sample(ref, 0, "a"), sample(other, 1, "b")}, {}, mask, {});
    ASSERT_TRUE(on_own_grids(own));
    const Grid g = reference_grid(own, "1");
    EXPECT_EQ(g.affine, ref.affine);
    for (Interpolation m : {Interpolation::Trilinear, Interpolation::Sinc}) {
      const Study on_ref = resample_study(*device, own, g, m);
      EXPECT_FALSE(on_own_grids(on_ref));
      const Classification got = classify(*device, on_ref, o);
      EXPECT_EQ(got.labels.grid.affine, ref.affine) << "outputs carry the reference affine";
      const double dice = mean_dice(got.labels, want.labels, 3);
      EXPECT_GE(dice, 0.99) << "spacing " << other.spacing[0] << ", interpolation " << int(m);
      std::printf("[ dice     ] second channel at %.1f mm, %s: %.4f\n", other.spacing[0],
                  m == Interpolation::Sinc ? "sinc" : "trilinear", dice);
    }
  }
}

TEST(GridsClassify, DefaultGridIsFinestCoveringMaskAndMmCubes) {
  const Grid ref = centred({44, 44, 44}, {1, 1, 1}, 0);
  const Grid fine = centred({64, 64, 56}, {0.8, 0.8, 0.9}, 20);
  const Grid small = centred({10, 10, 10}, {0.5, 0.5, 0.5}, 0);  // finest, covers little
  const Volume mask = ball_mask(ref, 20);
  const Study s = make_study_on_grids(
      {sample(ref, 0, "a"), sample(fine, 1, "b"), sample(small, 1, "c")}, {}, mask, {});
  EXPECT_EQ(reference_grid(s, "").affine, fine.affine);
  EXPECT_EQ(reference_grid(s, "finest").affine, small.affine);
  EXPECT_EQ(reference_grid(s, "mask").dims, ref.dims);
  const Grid cubes = reference_grid(s, "mm=2");
  EXPECT_EQ(cubes.dims, (std::array<int64_t, 3>{26, 26, 26}));  // ceil(64*0.8/2), ceil(56*0.9/2)
  // Same corner, same axes as the default's grid.
  const auto c0 = cubes.world(-0.5, -0.5, -0.5), f0 = fine.world(-0.5, -0.5, -0.5);
  for (int a = 0; a < 3; ++a) EXPECT_NEAR(c0[a], f0[a], 1e-9);
  EXPECT_NEAR(cubes.affine[0], fine.affine[0] / 0.8 * 2, 1e-12);
  EXPECT_EQ(error_of([&] { reference_grid(s, "mm=0"); }),
            "--grid: \"mm=0\": mm= takes a voxel size from 0.05 to 100 mm");
  EXPECT_NE(error_of([&] { reference_grid(s, "t9"); }).find("--grid: no volume \"t9\""),
            std::string::npos);
  // Without a mask, every reference voxel outside a channel is left out.
  const Study nomask =
      make_study_on_grids({sample(ref, 0, "a"), sample(small, 1, "c")}, {}, std::nullopt, {});
  auto device = Device::open();
  const Study r = resample_study(*device, nomask, ref);
  ASSERT_TRUE(r.mask.has_value());
  const auto inside = r.mask_bytes();
  const int64_t n = std::count(inside.begin(), inside.end(), 1);
  EXPECT_GT(n, 0);
  EXPECT_LE(n, 6 * 6 * 6);  // the small grid's 5 mm box holds at most 6^3 reference voxels
}

namespace {

using Outcome = voxfuse::test::CliOutcome;
using voxfuse::test::run_cli;

}  // namespace

// The sagittal T1 resampled onto the oblique field map's grid: labels carry that grid's
// affine. Series of two exams are one line of refusal, and nothing is written.
TEST(GridsData, ClassifyDicomSeriesOnTheFieldMapGrid) {
  VOXFUSE_REQUIRE_DATA("dicom/dcm_qa_xa30/In");
  const std::string dir = test::scratch_dir();
  const std::string exam = data_root + "/dicom/dcm_qa_xa30/In";
  const Outcome c = run_cli(
      dir, "-q classify '" + exam + "#5' '" + exam + "#9' --grid 2 -k 3 -o " + dir + "/cls");
  ASSERT_EQ(c.status, 0) << c.err;
  const Volume labels = read_volume(dir + "/cls/labels.nii.gz");
  const Volume fmap = read_volume(exam + "#9");
  EXPECT_LE(grid_difference(labels.grid, fmap.grid), 1e-4) << "labels on the field map's grid";
  const std::string other = data_root + "/dicom/dcm_qa_xa30i/In#9001";
  const Outcome r =
      run_cli(dir, "-q classify '" + exam + "#5' '" + other + "' -k 2 -o " + dir + "/no");
  EXPECT_NE(r.status, 0);
  // One error line (after any warning about skipped secondary captures).
  const size_t at = r.err.find("voxfuse: error: ");
  ASSERT_NE(at, std::string::npos) << r.err;
  EXPECT_NE(r.err.find("not in the world frame of", at), std::string::npos) << r.err;
  EXPECT_EQ(std::count(r.err.begin() + long(at), r.err.end(), '\n'), 1) << r.err;
  EXPECT_FALSE(std::filesystem::exists(dir + "/no"));
}

TEST(GridsCli, TransformAndGridOptionsRefuseBadValues) {
  const std::string dir = test::scratch_dir();
  const Grid g = centred({12, 12, 12}, {1, 1, 1}, 0);
  write_nifti(dir + "/a.nii", sample(g, 0, "a"));
  write_nifti(dir + "/b.nii", sample(centred({10, 10, 10}, {1.3, 1.3, 1.3}, 30), 1, "b"));
  for (const auto& [args, piece] : std::vector<std::pair<std::string, std::string>>{
           {"--transform b=" + dir + "/none.txt", dir + "/none.txt: cannot open"},
           {"--transform b", "is not VOLUME=FILE"},
           {"--transform c=" + dir + "/a.nii", "no volume \"c\""},
           {"--grid mm=x", "mm= takes a voxel size"},
           {"--interpolation cubic", "(trilinear or sinc)"}}) {
    const Outcome r = run_cli(dir, "-q classify " + dir + "/a.nii " + dir + "/b.nii -k 2 " + args +
                                       " -o " + dir + "/out");
    EXPECT_NE(r.status, 0) << args;
    EXPECT_NE(r.err.find(piece), std::string::npos) << args << ": " << r.err;
    EXPECT_EQ(std::count(r.err.begin(), r.err.end(), '\n'), 1) << r.err;
    EXPECT_FALSE(std::filesystem::exists(dir + "/out"));
  }
}

// `voxfuse surfaces` of probabilities on their own grids in one world frame: each material's
// mesh is extracted on its own grid in world millimetres (no resampling), so both balls
// come out whole, of the volume the analytic balls have; the scaled frame (no world) refuses
// them in one line.
TEST(GridsCli, SurfacesOfProbabilitiesOnTheirOwnGrids) {
  const std::string dir = test::scratch_dir();
  std::filesystem::create_directories(dir + "/probs");
  auto ball = [](const Grid& g, std::array<double, 3> c, double r) {
    std::vector<float> v(size_t(g.voxels()));
    for (int64_t z = 0; z < g.dims[2]; ++z)
      for (int64_t y = 0; y < g.dims[1]; ++y)
        for (int64_t x = 0; x < g.dims[0]; ++x) {
          const auto w = g.world(double(x), double(y), double(z));
          const double d = std::sqrt((w[0] - c[0]) * (w[0] - c[0]) + (w[1] - c[1]) * (w[1] - c[1]) +
                                     (w[2] - c[2]) * (w[2] - c[2]));
          v[size_t(g.index(x, y, z))] = float(std::clamp(r - d + 0.5, 0.0, 1.0));
        }
    return Volume::from_float(g, v);
  };
  write_nifti(dir + "/probs/prob_1.nii.gz",
              ball(centred({40, 40, 40}, {1, 1, 1}, 0), {-6, 0, 0}, 8));
  write_nifti(dir + "/probs/prob_2.nii.gz",
              ball(centred({36, 36, 30}, {1.2, 1.1, 1.3}, 25), {7, 2, 1}, 7));
  const Outcome r = run_cli(dir, "-q surfaces " + dir + "/probs -o " + dir + "/meshes");
  ASSERT_EQ(r.status, 0) << r.err;
  // The report's rows: material, vertices, triangles, area, volume mL, closed.
  for (const auto& [name, radius] : {std::pair<std::string, double>{"1", 8}, {"2", 7}}) {
    const size_t at = r.out.find("\n  " + name + " ");
    ASSERT_NE(at, std::string::npos) << r.out;
    std::istringstream row(r.out.substr(at + 1));
    std::string material, closed;
    double vertices, triangles, area, ml;
    row >> material >> vertices >> triangles >> area >> ml >> closed;
    const double truth = 4.0 / 3.0 * M_PI * radius * radius * radius / 1000;
    EXPECT_NEAR(ml, truth, 0.05 * truth) << r.out;
    EXPECT_EQ(closed, "yes") << r.out;
  }
  const Outcome scaled =
      run_cli(dir, "-q surfaces " + dir + "/probs --frame scaled -o " + dir + "/scaled");
  EXPECT_NE(scaled.status, 0);
  EXPECT_NE(scaled.err.find("the scaled frame needs one grid"), std::string::npos) << scaled.err;
  EXPECT_EQ(std::count(scaled.err.begin(), scaled.err.end(), '\n'), 1) << scaled.err;
}

// `voxfuse info` on volumes of other grids: whether they form a study on their own grids
// (one world frame, overlapping boxes), and why not.
TEST(GridsCli, InfoSaysWhetherOwnGridsFormAStudy) {
  const std::string dir = test::scratch_dir();
  const Grid g = centred({12, 12, 12}, {1, 1, 1}, 0);
  write_nifti(dir + "/a.nii", sample(g, 0, "a"));
  write_nifti(dir + "/b.nii", sample(centred({10, 10, 10}, {1.3, 1.3, 1.3}, 30), 1, "b"));
  Grid mni = centred({10, 10, 10}, {1.3, 1.3, 1.3}, 0);
  mni.sform_code = mni.qform_code = 4;
  write_nifti(dir + "/mni.nii", sample(mni, 1, "mni"));
  Grid far = g;
  far.affine[3] += 500;  // 500 mm to the right
  write_nifti(dir + "/far.nii", sample(far, 1, "far"));
  const Outcome own = run_cli(dir, "info " + dir + "/a.nii " + dir + "/b.nii");
  ASSERT_EQ(own.status, 0) << own.err;
  EXPECT_NE(own.out.find("aligned study: no: "), std::string::npos) << own.out;
  EXPECT_NE(own.out.find("own grids: yes, 2 volumes in one world frame (scanner)"),
            std::string::npos)
      << own.out;
  EXPECT_NE(own.out.find("`voxfuse render`, scenes and the viewer sample each on its own grid"),
            std::string::npos)
      << own.out;
  const Outcome other = run_cli(dir, "info " + dir + "/a.nii " + dir + "/mni.nii");
  ASSERT_EQ(other.status, 0) << other.err;
  EXPECT_NE(other.out.find("own grids: no: " + dir + "/mni.nii: not in the world frame of " + dir +
                           "/a.nii (MNI vs scanner); --same-frame if they are"),
            std::string::npos)
      << other.out;
  const Outcome told = run_cli(dir, "info " + dir + "/a.nii " + dir + "/mni.nii --same-frame");
  EXPECT_NE(told.out.find("own grids: yes, 2 volumes in one world frame (--same-frame)"),
            std::string::npos)
      << told.out;
  const Outcome apart = run_cli(dir, "info " + dir + "/a.nii " + dir + "/far.nii");
  EXPECT_NE(apart.out.find("own grids: no: " + dir + "/far.nii: does not overlap"),
            std::string::npos)
      << apart.out;
  // One grid: the aligned verdict alone.
  write_nifti(dir + "/c.nii", sample(g, 1, "c"));
  const Outcome one = run_cli(dir, "info " + dir + "/a.nii " + dir + "/c.nii");
  EXPECT_NE(one.out.find("aligned study: yes, 2 channels on one grid"), std::string::npos);
  EXPECT_EQ(one.out.find("own grids"), std::string::npos) << one.out;
}

namespace {

// The rendering tests' channels in dir: a (channel 0) and b_same (channel 1) on a 40^3 1 mm
// grid, b_own (channel 1) on a turned, coarser grid reaching past a's box (so a's grid holds
// no voxel outside it), b_mni the same in MNI space. Returns b_own's grid.
Grid write_render_fixtures(const std::string& dir) {
  const Grid g = centred({40, 40, 40}, {1, 1, 1}, 0);
  write_nifti(dir + "/a.nii", sample(g, 0, "a"));
  write_nifti(dir + "/b_same.nii", sample(g, 1, "b"));
  const Grid turned = centred({60, 60, 60}, {1.2, 1.2, 1.2}, 20);
  write_nifti(dir + "/b_own.nii", sample(turned, 1, "b"));
  Grid mni = turned;
  mni.sform_code = mni.qform_code = 4;
  write_nifti(dir + "/b_mni.nii", sample(mni, 1, "b"));
  return turned;
}

}  // namespace

// `voxfuse render` of channels on their own grids in one world frame: each sampled on its own
// grid by the ray caster (or, with --interpolation sinc, resampled onto the reference grid),
// the picture is the one of the same channels sampled on one grid (within the two grids'
// interpolation); another frame is one line of refusal and no image.
TEST(GridsCli, RenderSamplesOwnGridsOnTheReferenceGrid) {
  const std::string dir = test::scratch_dir();
  write_render_fixtures(dir);
  // Ramps over the core and the spot (the default's median-to-99th-percentile ramp of
  // channel b is a step at the shell's flat 300, which rounding anywhere flips).
  std::ofstream(dir + "/a.json") << R"({"points": [[150, 0, 0, 0, 0], [220, 1, 0.5, 0.2, 0.4],
                                      [340, 1, 1, 0.8, 0.9]]})";
  std::ofstream(dir + "/b.json") << R"({"points": [[120, 0.2, 0.4, 1, 0.6], [210, 0.3, 1, 0.5, 0.3],
                                      [290, 0, 0, 0, 0]]})";
  const std::string view = " --size 96 96 --mode MF-OPP --fit grid --grid a --tf " + dir +
                           "/a.json --tf " + dir + "/b.json";
  const Outcome one = run_cli(
      dir, "-q render " + dir + "/a.nii " + dir + "/b_same.nii" + view + " -o " + dir + "/one.png");
  ASSERT_EQ(one.status, 0) << one.err;
  const Image a = read_image(dir + "/one.png");
  double lit = 0;
  for (float v : a.rgba) lit += v;
  EXPECT_GT(lit / a.rgba.size(), 0.02) << "a blank picture";
  for (const std::string interpolation : {"trilinear", "sinc"}) {
    SCOPED_TRACE(interpolation);
    const std::string png = dir + "/own_" + interpolation + ".png";
    const Outcome own = run_cli(dir, "render " + dir + "/a.nii " + dir + "/b_own.nii" + view +
                                         " --interpolation " + interpolation + " -o " + png);
    ASSERT_EQ(own.status, 0) << own.err;
    const std::string said = interpolation == "sinc"
                                 ? "resampled onto a 40x40x40 reference grid"
                                 : "each channel sampled on its own grid, rays on a 40x40x40";
    EXPECT_NE(own.err.find(said), std::string::npos) << own.err;
    const Image b = read_image(png);
    ASSERT_EQ(a.rgba.size(), b.rgba.size());
    double diff = 0;
    for (size_t i = 0; i < a.rgba.size(); ++i) diff += std::fabs(a.rgba[i] - b.rgba[i]);
    std::printf("%s: mean difference from the one-grid picture %.2f/255\n", interpolation.c_str(),
                diff / a.rgba.size() * 255);
    EXPECT_LT(diff / a.rgba.size(), 2.0 / 255) << "mean difference from the one-grid picture";
  }
  const Outcome other = run_cli(dir, "-q render " + dir + "/a.nii " + dir + "/b_mni.nii" + view +
                                         " -o " + dir + "/other.png");
  EXPECT_NE(other.status, 0);
  EXPECT_NE(other.err.find("not in the world frame of"), std::string::npos) << other.err;
  EXPECT_EQ(std::count(other.err.begin(), other.err.end(), '\n'), 1) << other.err;
  EXPECT_FALSE(std::filesystem::exists(dir + "/other.png"));
}

namespace {

// Where a picture shows something: max(r, g, b) above 0.1 per pixel.
std::vector<bool> silhouette(const Image& img) {
  std::vector<bool> on(size_t(img.width) * img.height);
  for (size_t p = 0; p < on.size(); ++p)
    on[p] = std::max({img.rgba[4 * p], img.rgba[4 * p + 1], img.rgba[4 * p + 2]}) > 0.1f;
  return on;
}

// How far apart two silhouettes' left and right edges are, row by row, over the rows of b
// (the smaller volume's picture) but its first and last two: the median in pixels.
double median_edge_offset(const std::vector<bool>& a, const std::vector<bool>& b, int w, int h) {
  int first = h, last = -1;
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w; ++x)
      if (b[size_t(y) * w + x]) first = std::min(first, y), last = std::max(last, y);
  std::vector<double> off;
  for (int y = first + 2; y <= last - 2; ++y) {
    int al = w, ar = -1, bl = w, br = -1;
    for (int x = 0; x < w; ++x) {
      if (a[size_t(y) * w + x]) al = std::min(al, x), ar = std::max(ar, x);
      if (b[size_t(y) * w + x]) bl = std::min(bl, x), br = std::max(br, x);
    }
    if (ar < 0 || br < 0) continue;
    off.push_back(std::abs(al - bl));
    off.push_back(std::abs(ar - br));
  }
  if (off.size() < 20) return 1e9;  // too few rows to judge
  std::nth_element(off.begin(), off.begin() + off.size() / 2, off.end());
  return off[off.size() / 2];
}

}  // namespace

// One MR exam's sagittal 3D T1 (2 mm, PIR) and its oblique field map (3.4 mm, 3.5 degrees from
// axial) share a frame of reference: rendered in one frame, seen from behind, the head's
// outline in the field map's slab is where the T1's is. A 10 mm shift of the field map (a
// --transform) moves it off, so the check can fail.
TEST(GridsData, SagittalT1AndObliqueFieldMapLineUpInOneFrame) {
  VOXFUSE_REQUIRE_DATA("dicom/dcm_qa_xa30/In");
  const std::string dir = test::scratch_dir();
  const std::string exam = data_root + "/dicom/dcm_qa_xa30/In";
  std::ofstream(dir + "/shift.txt") << "1 0 0 10\n0 1 0 0\n0 0 1 0\n0 0 0 1\n";
  const std::string view =
      " --grid 1 --mode PF-OPP --decision fixed --fit grid --ortho --size 256 256 --azimuth 0 "
      "--elevation 0 --no-shading";
  auto render = [&](int index, const std::string& extra, const std::string& name) {
    const Outcome r =
        run_cli(dir, "-q render '" + exam + "#5' '" + exam + "#8.1'" + view + " --index " +
                         std::to_string(index) + extra + " -o " + dir + "/" + name);
    EXPECT_EQ(r.status, 0) << r.err;
    return read_image(dir + "/" + name);
  };
  const Image t1 = render(0, "", "t1.png"), fmap = render(1, "", "fmap.png"),
              moved = render(1, " --transform 2=" + dir + "/shift.txt", "moved.png");
  ASSERT_EQ(t1.rgba.size(), fmap.rgba.size());
  ASSERT_EQ(t1.rgba.size(), moved.rgba.size());
  const std::vector<bool> a = silhouette(t1), b = silhouette(fmap), c = silhouette(moved);
  const auto count = [](const std::vector<bool>& m) {
    return std::count(m.begin(), m.end(), true);
  };
  ASSERT_GT(count(a), 5000) << "the T1 shows up";
  ASSERT_GT(count(b), 3000) << "the field map shows up";
  EXPECT_GT(count(a), count(b)) << "the field map's slab is part of the head";
  // Measured: 1 pixel (the pixel is about 1.6 mm) aligned, 5 pixels shifted.
  const double aligned = median_edge_offset(a, b, t1.width, t1.height),
               shifted = median_edge_offset(a, c, t1.width, t1.height);
  std::printf("median edge offset: %.1f px aligned, %.1f px shifted 10 mm\n", aligned, shifted);
  EXPECT_LE(aligned, 1.5);
  EXPECT_GE(shifted, 3.0);
}

// A scene's cluster takes objects on their own grids as `voxfuse render` does: resampled onto
// the reference grid ("grids"), an object's "transform" composed in first; a volume in
// another world frame is refused naming the scene and the cluster, unless "same_frame".
TEST(GridsScene, ObjectsOnTheirOwnGridsMeetOnTheReferenceGrid) {
  const std::string dir = test::scratch_dir();
  const Grid turned = write_render_fixtures(dir);
  // b_own moved 6 mm along x in its world, and the matrix that brings it back.
  Volume moved = sample(turned, 1, "b");
  moved.grid.affine[3] += 6;
  write_nifti(dir + "/b_moved.nii", moved);
  std::ofstream(dir + "/back.txt") << "1 0 0 -6\n0 1 0 0\n0 0 1 0\n0 0 0 1\n";
  auto scene = [&](const std::string& name, const std::string& b, const std::string& extra,
                   const std::string& object_extra = "") {
    std::ofstream(dir + "/" + name + ".json")
        << R"({"output": {"size": [96, 96]}, "camera": {"fit": "grid"}, "clusters": [{)"
        << R"("objects": [{"file": "a.nii"}, {"file": ")" << b << "\"" << object_extra << "}], "
        << R"("fusion": {"method": "MF-OPP"})" << extra << "}]}";
    return run_cli(dir, "-q render " + dir + "/" + name + ".json -o " + dir + "/" + name + ".png");
  };
  const Outcome one = scene("one", "b_same.nii", "");
  ASSERT_EQ(one.status, 0) << one.err;
  const Outcome own = scene("own", "b_own.nii", R"(, "grids": {"reference": 1})");
  ASSERT_EQ(own.status, 0) << own.err;
  const Outcome back = scene("back", "b_moved.nii", "", R"(, "transform": "back.txt")");
  ASSERT_EQ(back.status, 0) << back.err;
  const Image a = read_image(dir + "/one.png");
  auto mean_difference = [&](const std::string& name) {
    const Image b = read_image(dir + "/" + name + ".png");
    EXPECT_EQ(a.rgba.size(), b.rgba.size());
    double diff = 0;
    for (size_t i = 0; i < a.rgba.size() && i < b.rgba.size(); ++i)
      diff += std::fabs(a.rgba[i] - b.rgba[i]);
    return diff / double(a.rgba.size());
  };
  double lit = 0;
  for (float v : a.rgba) lit += v;
  EXPECT_GT(lit / a.rgba.size(), 0.02) << "a blank picture";
  EXPECT_LT(mean_difference("own"), 2.0 / 255) << "own grid against one grid";
  EXPECT_LT(mean_difference("back"), 2.0 / 255) << "moved and brought back by its transform";
  // Without the transform the moved channel sits 6 mm off: the pictures differ.
  const Outcome off = scene("off", "b_moved.nii", "");
  ASSERT_EQ(off.status, 0) << off.err;
  EXPECT_GT(mean_difference("off"), 2.0 * mean_difference("back"));
  const Outcome other = scene("other", "b_mni.nii", "");
  EXPECT_NE(other.status, 0);
  EXPECT_NE(other.err.find("other.json: clusters[0]: "), std::string::npos) << other.err;
  EXPECT_NE(other.err.find("not in the world frame of"), std::string::npos) << other.err;
  EXPECT_EQ(std::count(other.err.begin(), other.err.end(), '\n'), 1) << other.err;
  EXPECT_FALSE(std::filesystem::exists(dir + "/other.png"));
  const Outcome vouched = scene("vouched", "b_mni.nii", R"(, "grids": {"same_frame": true})");
  EXPECT_EQ(vouched.status, 0) << vouched.err;
  const Outcome bad = scene("bad", "b_own.nii", R"(, "grids": {"interpolation": "cubic"})");
  EXPECT_NE(bad.status, 0);
  EXPECT_NE(bad.err.find("clusters[0].grids.interpolation"), std::string::npos) << bad.err;
}

// ray_grid, the one choice of `voxfuse render`, scene clusters and the Python Renderer:
// channels on their own grids are sampled there (trilinear), rays on the finest grid; as
// probabilities, under sinc, or for volumes on one grid given a reference grid, they are
// resampled onto it; volumes on one grid stay as they are.
TEST(GridsScene, RayGridSamplesOwnGridsAndResamplesTheRest) {
  auto device = Device::open();
  const Grid fine = centred({12, 12, 12}, {1, 1, 1}, 0);
  const Grid coarse = centred({8, 8, 8}, {1.6, 1.6, 1.6}, 20);
  const auto study = [&](const Grid& b) {
    return make_study_on_grids({sample(coarse, 0, "a"), sample(b, 1, "b")}, {}, std::nullopt, {});
  };
  Study own = study(fine);
  RayGrid r = ray_grid(*device, own, false, Interpolation::Trilinear, "");
  EXPECT_TRUE(r.per_volume);
  EXPECT_FALSE(r.resampled);
  EXPECT_EQ(r.reference.dims, fine.dims);  // the finest
  EXPECT_TRUE(on_own_grids(own));          // left as it was
  for (const auto& [materials, method] :
       {std::pair{true, Interpolation::Trilinear}, std::pair{false, Interpolation::Sinc}}) {
    Study s = study(fine);
    r = ray_grid(*device, s, materials, method, "");
    EXPECT_FALSE(r.per_volume);
    EXPECT_TRUE(r.resampled);
    EXPECT_FALSE(on_own_grids(s));
    EXPECT_EQ(s.grid.dims, fine.dims);
  }
  Study one = study(coarse);
  r = ray_grid(*device, one, false, Interpolation::Trilinear, "");
  EXPECT_FALSE(r.per_volume || r.resampled);
  EXPECT_EQ(r.reference.dims, coarse.dims);
  r = ray_grid(*device, one, false, Interpolation::Trilinear, "mm=2");
  EXPECT_TRUE(r.resampled);
  EXPECT_EQ(one.grid.dims, r.reference.dims);
  EXPECT_NE(r.reference.dims, coarse.dims);
  EXPECT_NE(error_of([&] {
              ray_grid(*device, one, false, Interpolation::Trilinear, "c");
            }).find("no volume \"c\""),
            std::string::npos);
}

// A scene's objects may name DICOM series (PATH#ID) on their own grids, as the commands take
// them; a file whose own name holds '#' is still that file.
TEST(GridsData, SceneObjectsNameDicomSeriesOnTheirOwnGrids) {
  VOXFUSE_REQUIRE_DATA("dicom/dcm_qa_xa30/In");
  const std::string dir = test::scratch_dir();
  const std::string exam = data_root + "/dicom/dcm_qa_xa30/In";
  std::ofstream(dir + "/exam.json")
      << R"({"output": {"size": [64, 64]}, "clusters": [{"objects": [{"file": ")" << exam
      << R"(#5"}, {"file": ")" << exam << R"(#8.1"}], "grids": {"reference": 1}, )"
      << R"("fusion": {"method": "MF-OPP"}}]})";
  const Outcome r = run_cli(dir, "-q render " + dir + "/exam.json -o " + dir + "/exam.png");
  ASSERT_EQ(r.status, 0) << r.err;
  const Image img = read_image(dir + "/exam.png");
  double lit = 0;
  for (size_t i = 0; i < img.rgba.size(); i += 4) lit += img.rgba[i] > 0.1f;
  EXPECT_GT(lit, 200) << "the head shows up";
  const Grid g = centred({8, 8, 8}, {1, 1, 1}, 0);
  write_nifti(dir + "/run#1.nii", sample(g, 0, "a"));
  std::ofstream(dir + "/hash.json")
      << R"({"output": {"size": [32, 32]}, "clusters": [{"objects": [{"file": "run#1.nii"}], )"
      << R"("fusion": {"method": "PF-OPP"}}]})";
  const Outcome h = run_cli(dir, "-q render " + dir + "/hash.json -o " + dir + "/hash.png");
  EXPECT_EQ(h.status, 0) << h.err;
  std::ofstream(dir + "/missing.json")
      << R"({"clusters": [{"objects": [{"file": "nope#3"}], "fusion": {"method": "PF-OPP"}}]})";
  const Outcome m = run_cli(dir, "-q render " + dir + "/missing.json -o " + dir + "/m.png");
  EXPECT_NE(m.status, 0);
  EXPECT_NE(m.err.find("clusters[0].objects[0].file: no such file \"nope\""), std::string::npos)
      << m.err;
}
