// Tests for studies: assembly from volumes and files, the alignment checks and their
// messages, the interleaved float view and the mask bytes.
#include <gtest/gtest.h>

#include <filesystem>

#include "grid_test_util.hpp"
#include "test_util.hpp"
#include "voxfuse/errors.hpp"
#include "voxfuse/io.hpp"
#include "voxfuse/study.hpp"

using namespace voxfuse;
using voxfuse::test::error_of;
using voxfuse::test::grid_of;
using voxfuse::test::ramp;
using voxfuse::test::scratch_dir;

namespace {}  // namespace

TEST(Study, InterleavedIsVoxelMajorAndScaled) {
  const Grid g = grid_of({3, 2, 1}, {1, 1, 1});
  Volume a = ramp(g, 0), b = ramp(g, 100);
  b.scl_slope = 2, b.scl_inter = 1;
  const Study s = make_study({a, b}, {"t1", "t2"});
  EXPECT_EQ(s.channel_count(), 2u);
  EXPECT_EQ(s.grid.dims, g.dims);
  EXPECT_EQ(s.names, (std::vector<std::string>{"t1", "t2"}));
  const std::vector<float> x = s.interleaved();
  ASSERT_EQ(x.size(), 12u);
  for (int v = 0; v < 6; ++v) {
    EXPECT_EQ(x[2 * v], float(v));
    EXPECT_EQ(x[2 * v + 1], float((100 + v) * 2 + 1));
  }
  EXPECT_EQ(s.mask_bytes(), std::vector<uint8_t>(6, 1));  // no mask: everything inside
}

TEST(Study, MaskBytesNonZeroInside) {
  const Grid g = grid_of({4, 1, 1}, {1, 1, 1});
  Volume m = Volume::from_float(g, {0, 0.5f, -1, std::nanf("")});
  const Study s = make_study({ramp(g, 0)}, {"c"}, m);
  EXPECT_EQ(s.mask_bytes(), (std::vector<uint8_t>{0, 1, 1, 0}));
}

TEST(Study, MisalignedSpacingNamesBothFiles) {
  const std::string dir = scratch_dir();
  write_nifti(dir + "/a.nii", ramp(grid_of({4, 3, 2}, {1, 1, 1}), 0));
  write_nifti(dir + "/b.nii", ramp(grid_of({4, 3, 2}, {1, 1, 1.5}), 0));
  EXPECT_EQ(error_of([&] {
              load_study({dir + "/a.nii", dir + "/b.nii"});
            }),
            dir + "/b.nii: not aligned with " + dir +
                "/a.nii: spacing differs by 0.5 mm (1x1x1 vs 1x1x1.5)");
}

TEST(Study, MisalignedDimsAffineAndMask) {
  const Grid g = grid_of({4, 3, 2}, {1, 1, 1});
  const Volume a = ramp(g, 0, "a.nii");
  EXPECT_EQ(error_of([&] {
              check_aligned(a, ramp(grid_of({4, 3, 3}, {1, 1, 1}), 0, "b.nii"), 1e-3);
            }),
            "b.nii: not aligned with a.nii: dims differ (4x3x2 vs 4x3x3)");
  // The affine alone moved by 2 mm: beyond 1e-3 mm, within a 5 mm tolerance.
  Volume shifted = ramp(g, 0, "c.nii");
  shifted.grid.affine[3] = 2;
  const std::string msg = error_of([&] { check_aligned(a, shifted, 1e-3); });
  EXPECT_NE(msg.find("c.nii: not aligned with a.nii: affine differs by 2 mm"), std::string::npos)
      << msg;
  EXPECT_NO_THROW(check_aligned(a, shifted, 5.0));
  EXPECT_NO_THROW(make_study({a, shifted}, {"a", "c"}, std::nullopt, 5.0));
  // Tiny float noise is accepted at the default tolerance.
  Volume noisy = ramp(g, 0, "n.nii");
  noisy.grid.affine[0] += 1e-6;
  EXPECT_NO_THROW(make_study({a, noisy}, {"a", "n"}));
  // A misfit mask is reported too.
  Volume mask = ramp(grid_of({4, 3, 2}, {2, 2, 2}), 0, "mask.nii");
  EXPECT_NE(
      error_of([&] { make_study({a}, {"a"}, mask); }).find("mask.nii: not aligned with a.nii"),
      std::string::npos);
}

TEST(Study, BadArguments) {
  const Grid g = grid_of({2, 2, 2}, {1, 1, 1});
  EXPECT_NE(error_of([&] { make_study({}, {}); }).find("no channels"), std::string::npos);
  EXPECT_NE(error_of([&] {
              make_study({ramp(g, 0)}, {"a", "b"});
            }).find("2 names for 1 channels"),
            std::string::npos);
  // Unnamed volumes get names, and messages use them.
  const Study s = make_study({ramp(g, 0), ramp(g, 1)}, {});
  EXPECT_EQ(s.names, (std::vector<std::string>{"channel0", "channel1"}));
  EXPECT_EQ(error_of([&] {
              make_study({ramp(g, 0), ramp(grid_of({2, 2, 3}, {1, 1, 1}), 0)}, {"t1", "pd"});
            }),
            "pd: not aligned with t1: dims differ (2x2x2 vs 2x2x3)");
  Volume broken = ramp(g, 0, "x.nii");
  broken.bytes.resize(3);
  EXPECT_NE(error_of([&] {
              make_study({ramp(g, 0), broken}, {"a", "x"});
            }).find("x.nii: holds 3 bytes"),
            std::string::npos);
}

TEST(Study, LoadIcbmCanonicalWithFieldMapMask) {
  VOXFUSE_REQUIRE_DATA("icbm152_avg152/canonical");
  const std::string c = data_root + "/icbm152_avg152/canonical/";
  const Study s = load_study({c + "avg152T1.nii", c + "avg152T2.nii", c + "avg152PD.nii"},
                             data_root + "/icbm152_avg152/toolbox_FieldMap/grey.nii");
  EXPECT_EQ(s.names, (std::vector<std::string>{"avg152T1", "avg152T2", "avg152PD"}));
  EXPECT_EQ(s.grid.dims, (std::array<int64_t, 3>{91, 109, 91}));
  EXPECT_EQ(s.channels[0].type, DataType::U8);  // native type kept
  const std::vector<float> x = s.interleaved();
  const int64_t v = s.grid.index(45, 54, 45);
  // nibabel 5.0.0 get_fdata() at [45, 54, 45]: T1 0.47450983198359609 (see test_io).
  EXPECT_NEAR(x[3 * v], 0.47450983198359609, 1e-7);
  for (int ch = 0; ch < 3; ++ch) EXPECT_EQ(x[3 * v + ch], s.channels[ch].value(v));
  const auto inside = s.mask_bytes();
  EXPECT_GT(std::count(inside.begin(), inside.end(), 1), 0);
  EXPECT_LT(std::count(inside.begin(), inside.end(), 1), int64_t(inside.size()));
}

TEST(Study, LoadBrainwebRawWithSpec) {
  VOXFUSE_REQUIRE_DATA("brainweb_mritc/t1.rawb.gz");
  const std::string b = data_root + "/brainweb_mritc/";
  StudyOptions opt;
  opt.raw_spec = parse_raw_spec("91x109x91:u8:2x2x2");
  const Study s = load_study({b + "t1.rawb.gz"}, b + "mask.rawb.gz", opt);
  EXPECT_EQ(s.names, std::vector<std::string>{"t1"});
  const auto inside = s.mask_bytes();
  EXPECT_EQ(std::count(inside.begin(), inside.end(), 1), 229786);  // mask sum, see test_io
}

TEST(Study, IslesPatientsDoNotAlign) {
  VOXFUSE_REQUIRE_DATA("isles2015");
  const std::string p1 = data_root + "/isles2015/_demo_stroke_20161027/t1c_bias.nii";
  const std::string p3 = data_root + "/isles2015/_demo_stroke_20161027b/t1c_bias.nii";
  EXPECT_EQ(error_of([&] {
              load_study({p1, p3});
            }),
            p3 + ": not aligned with " + p1 + ": dims differ (96x110x72 vs 96x110x71)");
}
