// Tests for transforms of registration tools: fixtures written by hand in each documented
// format (ITK / ANTs text, ANTs MATLAB v4 binary, FSL FLIRT, plain 4x4), checked against
// points mapped by hand; a round trip (a volume moved by a known transform and brought back
// resamples onto the original); one-line errors on bad files; the classify command line.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdint>
#include <cstring>
#include <fstream>

#include "test_util.hpp"
#include "voxfuse/affine.hpp"
#include "voxfuse/grids.hpp"
#include "voxfuse/io.hpp"
#include "voxfuse/transform.hpp"

using namespace voxfuse;
using voxfuse::test::error_of;
using voxfuse::test::scratch_dir;

namespace {

std::string write(const std::string& path, const std::string& text) {
  std::ofstream(path, std::ios::binary) << text;
  return path;
}

Grid grid_of(std::array<int64_t, 3> dims, Affine a) {
  Grid g;
  g.dims = dims;
  for (int i = 0; i < 3; ++i)
    g.spacing[i] = std::sqrt(a[i] * a[i] + a[4 + i] * a[4 + i] + a[8 + i] * a[8 + i]);
  g.affine = a;
  return g;
}

const Affine kIdentity = {1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1};

// World position of voxel v after composing `w` into g's affine.
std::array<double, 3> moved(const Affine& w, const Grid& g, std::array<double, 3> v) {
  return affine_apply(affine_multiply(w, g.affine), v);
}

void expect_point(const std::array<double, 3>& got, const std::array<double, 3>& want) {
  for (int a = 0; a < 3; ++a) EXPECT_NEAR(got[a], want[a], 1e-9) << "axis " << a;
}

// A MATLAB v4 matrix: little-endian doubles, column by column.
std::string mat4(const std::string& name, int rows, int cols, const std::vector<double>& v) {
  std::string s(20, '\0');
  const int32_t h[5] = {0, rows, cols, 0, int32_t(name.size() + 1)};
  std::memcpy(&s[0], h, 20);
  s += name;
  s += '\0';
  std::string data(v.size() * 8, '\0');
  std::memcpy(&data[0], v.data(), data.size());
  return s + data;
}

}  // namespace

// Rotation of 90 degrees about z and 10 mm along x, in LPS, fixed -> moving: the moving
// point (1, 2, 3) RAS is (-1, -2, 3) LPS = M x + t for x = (-2, 11, 3) LPS = (2, -11, 3) RAS.
TEST(Transform, ItkTextAffineIsInvertedIntoRas) {
  const std::string dir = scratch_dir();
  const Grid g = grid_of({4, 4, 4}, kIdentity);
  for (const char* type : {"AffineTransform_double_3_3", "MatrixOffsetTransformBase_double_3_3"}) {
    const std::string f = write(dir + "/t.txt", std::string("#Insight Transform File V1.0\n"
                                                            "#Transform 0\nTransform: ") +
                                                    type +
                                                    "\nParameters: 0 -1 0 1 0 0 0 0 1 10 0 0\n"
                                                    "FixedParameters: 0 0 0\n");
    expect_point(moved(read_transform(f, g), g, {1, 2, 3}), {2, -11, 3});
  }
  // The centre: T(x) = M (x - c) + t + c with c = (5, 0, 0) LPS gives x = (3, 16, 3) LPS.
  const std::string c = write(dir + "/c.tfm",
                              "#Insight Transform File V1.0\r\n#Transform 0\r\nTransform: "
                              "AffineTransform_double_3_3\r\nParameters: 0 -1 0 1 0 0 0 0 1 10 0 "
                              "0\r\nFixedParameters: 5 0 0\r\n");
  expect_point(moved(read_transform(c, g), g, {1, 2, 3}), {-3, -16, 3});
}

TEST(Transform, AntsBinaryMatMatchesItkText) {
  const std::string dir = scratch_dir();
  const Grid g = grid_of({4, 4, 4}, {2, 0, 0, -3, 0, 2, 0, 1, 0, 0, 2, 7, 0, 0, 0, 1});
  const std::string f =
      write(dir + "/0GenericAffine.mat",
            mat4("AffineTransform_double_3_3", 12, 1, {0, -1, 0, 1, 0, 0, 0, 0, 1, 10, 0, 0}) +
                mat4("fixed", 3, 1, {5, 0, 0}));
  const Affine w = read_transform(f, g);
  // The moving voxel at world (1, 2, 3) RAS lands at (-3, -16, 3), as the text form above.
  const std::array<double, 3> v = affine_apply(affine_inverse(g.affine), {1, 2, 3});
  expect_point(moved(w, g, v), {-3, -16, 3});
  // A file without the transform names what it holds.
  const std::string other = write(dir + "/x.mat", mat4("something", 1, 1, {1}));
  EXPECT_EQ(error_of([&] { read_transform(other, g); }),
            other + ": no AffineTransform_double_3_3 in its MATLAB matrices (something)");
  const std::string cut = write(dir + "/cut.mat", mat4("fixed", 3, 1, {1, 2, 3}).substr(0, 30));
  EXPECT_NE(error_of([&] { read_transform(cut, g); }).find("truncated MATLAB v4 matrix"),
            std::string::npos);
}

// FLIRT: 4 mm along scaled x. With a positive determinant x is mirrored: source voxel 5 is
// scaled x (9 - 5) * 2 = 8, then 12, which is reference voxel j with (19 - j) * 1 = 12, j = 7,
// at world 7 + 100 = 107. With a negative determinant no mirror: scaled 10, then 14, voxel 7
// of a -2 mm axis, world -14.
TEST(Transform, FslFlirtScaledVoxelsWithTheMirror) {
  const std::string dir = scratch_dir();
  const std::string f = write(dir + "/flirt.mat", "1 0 0 4\n0 1 0 0\n0 0 1 0\n0 0 0 1\n");
  const Grid src = grid_of({10, 10, 10}, {2, 0, 0, 0, 0, 2, 0, 0, 0, 0, 2, 0, 0, 0, 0, 1});
  const Grid ref = grid_of({20, 20, 20}, {1, 0, 0, 100, 0, 1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1});
  expect_point(moved(read_transform(f, src, &ref), src, {5, 3, 0}), {107, 6, 0});
  const Grid neg = grid_of({10, 10, 10}, {-2, 0, 0, 0, 0, 2, 0, 0, 0, 0, 2, 0, 0, 0, 0, 1});
  expect_point(moved(read_transform(f, neg, &neg), neg, {5, 0, 0}), {-14, 0, 0});
  EXPECT_EQ(error_of([&] { read_transform(f, src); }),
            f + ": an FSL FLIRT matrix needs its reference image (VOLUME=FILE,REF)");
}

TEST(Transform, PlainWorldMatrixAndBadFiles) {
  const std::string dir = scratch_dir();
  const Grid g = grid_of({4, 4, 4}, kIdentity);
  const std::string f = write(dir + "/w.txt", "1 0 0 5\n0 1 0 0\n0 0 1 0\n0 0 0 1\n");
  expect_point(moved(read_transform(f, g), g, {1, 2, 3}), {6, 2, 3});
  const std::string bad = write(dir + "/b.txt", "1 0 0 5\n0 1 0 0\n0 0 1 0\n");
  EXPECT_EQ(error_of([&] { read_transform(bad, g); }),
            bad + ": 12 numbers where a 4x4 matrix has 16");
  const std::string flat = write(dir + "/f.txt", "1 0 0 5\n0 0 0 0\n0 0 1 0\n0 0 0 1\n");
  EXPECT_NE(error_of([&] { read_transform(flat, g); }).find(flat + ": the matrix is singular"),
            std::string::npos);
  const std::string word = write(dir + "/n.txt", "1 0 0 x\n");
  EXPECT_EQ(error_of([&] { read_transform(word, g); }), word + ": matrix: \"x\" is not a number");
  const std::string euler =
      write(dir + "/e.txt",
            "#Insight Transform File V1.0\nTransform: Euler3DTransform_double_3_3\n"
            "Parameters: 0 0 0 0 0 0\nFixedParameters: 0 0 0\n");
  EXPECT_NE(error_of([&] { read_transform(euler, g); }).find("transform type Euler3DTransform"),
            std::string::npos);
  const std::string few =
      write(dir + "/p.txt",
            "#Insight Transform File V1.0\nTransform: AffineTransform_double_3_3\n"
            "Parameters: 1 0 0 0 1 0 0 0 1\n");
  EXPECT_EQ(error_of([&] { read_transform(few, g); }),
            few + ": 9 parameters where a 3D affine transform has 12");
  EXPECT_EQ(error_of([&] { read_transform(dir + "/none.txt", g); }),
            dir + "/none.txt: cannot open the transform file");
  EXPECT_EQ(error_of([&] { parse_volume_transform("t1.nii"); }),
            "--transform: \"t1.nii\" is not VOLUME=FILE (or VOLUME=FILE,REFERENCE)");
  const VolumeTransform t = parse_volume_transform("t2=flirt.mat,t1.nii");
  EXPECT_EQ(t.volume, "t2");
  EXPECT_EQ(t.file, "flirt.mat");
  EXPECT_EQ(t.reference, "t1.nii");
}

// A volume whose world was moved by a known rigid transform, brought back by the ITK file a
// registration would write for it, resamples onto the original grid as the original.
TEST(Transform, RoundTripMovedVolumeResamplesOntoTheOriginal) {
  const std::string dir = scratch_dir();
  Grid g = grid_of({30, 28, 26}, {1, 0, 0, -15, 0, 1.1, 0, -14, 0, 0, 1.2, -13, 0, 0, 0, 1});
  std::vector<float> v(size_t(g.voxels()));
  for (int64_t z = 0; z < g.dims[2]; ++z)
    for (int64_t y = 0; y < g.dims[1]; ++y)
      for (int64_t x = 0; x < g.dims[0]; ++x)
        v[size_t(g.index(x, y, z))] = float(100 + 50 * std::sin(0.3 * x) * std::cos(0.2 * y) + z);
  const Volume original = Volume::from_float(g, v);
  write_nifti(dir + "/original.nii", original);
  // Moved: 15 degrees about z at (10, 10, 10), then (3, -2, 1) mm.
  const double a = 15 * M_PI / 180, c = std::cos(a), s = std::sin(a);
  Affine t_moved = {c, -s, 0, 0, s, c, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1};
  for (int i = 0; i < 3; ++i) {
    double off = (i == 0 ? 3 : i == 1 ? -2 : 1) + 10;
    for (int j = 0; j < 3; ++j) off -= t_moved[i * 4 + j] * 10;
    t_moved[i * 4 + 3] = off;
  }
  Volume moved_volume = original;
  moved_volume.grid.affine = affine_multiply(t_moved, g.affine);
  write_nifti(dir + "/moved.nii", moved_volume);
  // The registration's answer, fixed (original) -> moving in LPS: diag(-1,-1,1) T diag(-1,-1,1).
  const Affine f = {-1, 0, 0, 0, 0, -1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1};
  const Affine t = affine_multiply(f, affine_multiply(t_moved, f));
  char params[512];
  std::snprintf(params, sizeof params,
                "%.17g %.17g %.17g %.17g %.17g %.17g %.17g %.17g %.17g %.17g %.17g %.17g", t[0],
                t[1], t[2], t[4], t[5], t[6], t[8], t[9], t[10], t[3], t[7], t[11]);
  write(dir + "/back.txt", std::string("#Insight Transform File V1.0\n#Transform 0\n"
                                       "Transform: AffineTransform_double_3_3\nParameters: ") +
                               params + "\nFixedParameters: 0 0 0\n");
  GridOptions o;
  o.transforms.push_back(parse_volume_transform("moved=" + dir + "/back.txt"));
  const Study st = load_study_on_grids({dir + "/original.nii", dir + "/moved.nii"}, "", {}, o);
  // Back on the original grid within float precision: one grid, no resampling needed.
  EXPECT_FALSE(on_own_grids(st, 1e-3));
  EXPECT_LE(grid_difference(st.channels[1].grid, g), 1e-4);
  // Without the transform it lies elsewhere, and resampling it onto the original's grid
  // through the transform gives the original values.
  const Study apart = load_study_on_grids({dir + "/original.nii", dir + "/moved.nii"}, "", {}, {});
  EXPECT_TRUE(on_own_grids(apart));
  auto device = Device::open();
  Volume back = moved_volume;
  back.grid.affine =
      affine_multiply(read_transform(dir + "/back.txt", back.grid), back.grid.affine);
  back.grid.affine[3] += 1e-2;  // off the grid by a hundredth of a voxel: resampled, not kept
  const Resampled r = resample(*device, back, g);
  const float* rv = reinterpret_cast<const float*>(r.values.bytes.data());
  int64_t checked = 0;
  for (int64_t z = 0; z < g.dims[2]; ++z)
    for (int64_t y = 0; y < g.dims[1]; ++y)
      for (int64_t x = 1; x < g.dims[0]; ++x) {
        const int64_t i = g.index(x, y, z);
        ASSERT_TRUE(r.valid[size_t(i)]);
        ASSERT_NEAR(rv[i], v[size_t(i)], 0.2) << x << "," << y << "," << z;
        ++checked;
      }
  EXPECT_GT(checked, 10000);
}
