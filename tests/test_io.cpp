// Tests for volume basics and the readers and writers: NIfTI round trips for every type,
// damaged headers and files, raw specs and sidecars, images, atomic writes, and real data
// checked against figures recorded with nibabel.
#include <gtest/gtest.h>
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>
#include <zlib.h>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <numeric>

#include "test_util.hpp"
#include "voxfuse/errors.hpp"
#include "voxfuse/io.hpp"
#include "voxfuse/volume.hpp"

// The largest malloc of this process, to see what nifti_clib allocates: malloc is defined
// here and forwards to glibc's, so the shared library's calls arrive too. Not with ASan, which
// brings its own malloc.
#if defined(__GLIBC__) && !defined(__SANITIZE_ADDRESS__)
#define VF_TRACK_MALLOC 1
#include <atomic>
namespace {
std::atomic<size_t> g_largest_malloc{0};
}
extern "C" void* __libc_malloc(size_t n);
extern "C" void* malloc(size_t n) {
  size_t seen = g_largest_malloc.load(std::memory_order_relaxed);
  while (n > seen && !g_largest_malloc.compare_exchange_weak(seen, n)) {
  }
  return __libc_malloc(n);
}
#else
#define VF_TRACK_MALLOC 0
#endif

namespace fs = std::filesystem;
using namespace voxfuse;
using voxfuse::test::error_of;
using voxfuse::test::scratch_dir;
using voxfuse::test::Tolerance;

namespace {

// --- helpers -------------------------------------------------------------------------------

#define EXPECT_ERROR_HAS(expr, ...)                                                           \
  do {                                                                                        \
    const std::string msg_ = error_of([&] { (void)(expr); });                                 \
    EXPECT_FALSE(msg_.empty()) << #expr << " did not throw";                                  \
    EXPECT_EQ(msg_.find('\n'), std::string::npos) << "multi-line message: " << msg_;          \
    for (const std::string& part_ : std::initializer_list<std::string>{__VA_ARGS__})          \
      EXPECT_NE(msg_.find(part_), std::string::npos) << "'" << part_ << "' not in: " << msg_; \
  } while (0)

// Rotation by 30 degrees about z, scaled by spacing, then translated: an oblique grid.
Affine oblique_affine(const std::array<double, 3>& s) {
  const double c = std::cos(M_PI / 6), n = std::sin(M_PI / 6);
  return {c * s[0], -n * s[1], 0,    -90,    n * s[0], c * s[1], 0, 126.5,
          0,        0,         s[2], -72.25, 0,        0,        0, 1};
}

// A small volume of type t whose values cover the type's range, on an oblique or flipped grid.
Volume make_volume(DataType t, bool flipped, std::array<int64_t, 3> dims = {5, 4, 3}) {
  Grid g;
  g.dims = dims;
  g.spacing = {1.5, 2.0, 2.5};
  g.affine = flipped ? Affine{-1.5, 0, 0, 90, 0, 2, 0, -126, 0, 0, 2.5, -72, 0, 0, 0, 1}
                     : oblique_affine(g.spacing);
  std::vector<float> v(size_t(g.voxels()));
  const double lo = t == DataType::U8 || t == DataType::U16 ? 0 : -1000;
  const double hi = t == DataType::U8 ? 255 : 30000;
  for (size_t i = 0; i < v.size(); ++i) v[i] = float(lo + std::fmod(i * 37.0, hi - lo + 1));
  if (t == DataType::F32) v[1] = 0.123456789f, v[2] = -1e-20f, v[3] = 3.4e38f;
  Volume vol = Volume::from_float_as(g, v, t);
  vol.scl_slope = 0.5;
  vol.scl_inter = -3;
  return vol;
}

void expect_affine_near(const Affine& a, const Affine& b, double tol) {
  for (int i = 0; i < 16; ++i) EXPECT_NEAR(a[i], b[i], tol) << "affine entry " << i;
}

std::vector<uint8_t> read_file(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  return {std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>()};
}

void write_file(const std::string& path, const void* data, size_t n) {
  std::ofstream out(path, std::ios::binary);
  out.write(static_cast<const char*>(data), std::streamsize(n));
}

// Overwrites bytes at offset in an uncompressed file (header surgery).
template <class T>
void patch(const std::string& path, size_t offset, T value) {
  std::fstream f(path, std::ios::binary | std::ios::in | std::ios::out);
  f.seekp(std::streamoff(offset));
  f.write(reinterpret_cast<const char*>(&value), sizeof value);
}

// Field offsets in a NIfTI-1 header.
constexpr size_t kDim = 40, kVoxOffset = 108, kQformCode = 252, kSformCode = 254, kSrowX = 280;

double sum_of(const Volume& v) {
  double s = 0;
  for (float x : v.to_float()) s += x;
  return s;
}

}  // namespace

// --- types, grids, scaling -----------------------------------------------------------------

TEST(Volume, TypeNamesParseBack) {
  for (DataType t : {DataType::U8, DataType::I16, DataType::U16, DataType::I32, DataType::F32})
    EXPECT_EQ(parse_type(type_name(t)), t);
  EXPECT_EQ(parse_type("uint8"), DataType::U8);
  EXPECT_EQ(parse_type("INT16"), DataType::I16);
  EXPECT_EQ(parse_type("float"), DataType::F32);
  EXPECT_EQ(type_size(DataType::U16), 2u);
  EXPECT_ERROR_HAS(parse_type("f64"), "f64", "u8");
}

TEST(Volume, ScalingAppliedAndZeroOrNanSlopeMeansNone) {
  Grid g;
  g.dims = {3, 1, 1};
  Volume v = Volume::from_float_as(g, {0, 10, 255}, DataType::U8);
  v.scl_slope = 0.5, v.scl_inter = 2;
  EXPECT_FLOAT_EQ(v.value(1), 7.0f);
  EXPECT_EQ(v.to_float(), (std::vector<float>{2, 7, 129.5f}));
  EXPECT_EQ(v.range(), (std::array<float, 2>{2, 129.5f}));
  v.scl_slope = 0;
  EXPECT_FLOAT_EQ(v.value(2), 255.0f);
  v.scl_slope = std::nanf("");
  EXPECT_FLOAT_EQ(v.value(1), 10.0f);
}

TEST(Volume, FromFloatAsRoundsAndClamps) {
  Grid g;
  g.dims = {5, 1, 1};
  Volume u8 = Volume::from_float_as(g, {-5, 1.4f, 1.6f, 300, std::nanf("")}, DataType::U8);
  EXPECT_EQ(u8.bytes, (std::vector<uint8_t>{0, 1, 2, 255, 0}));
  Volume i16 = Volume::from_float_as(g, {-40000, -1.6f, 0, 7, 40000}, DataType::I16);
  EXPECT_EQ(i16.to_float(), (std::vector<float>{-32768, -2, 0, 7, 32767}));
  EXPECT_ERROR_HAS(Volume::from_float(g, {1, 2}), "2 values", "5 voxels");
}

TEST(Volume, PlanarFloatsPutsScaledVolumesBackToBack) {
  Grid g;
  g.dims = {3, 1, 1};
  Volume a = Volume::from_float_as(g, {1, 2, 3}, DataType::U8);
  a.scl_slope = 2, a.scl_inter = -1;
  const Volume b = Volume::from_float_as(g, {-4, 5, 600}, DataType::I16);
  const Volume c = Volume::from_float(g, {0.25f, 0.5f, 0.75f});
  EXPECT_EQ(planar_floats({&a, &b, &c}),
            (std::vector<float>{1, 3, 5, -4, 5, 600, 0.25f, 0.5f, 0.75f}));
  const std::vector<Volume> all = {a, b, c};
  EXPECT_EQ(planar_floats(all), planar_floats({&a, &b, &c}));
  EXPECT_EQ(planar_floats(all, 1, 1), b.to_float());
  EXPECT_EQ(planar_floats(all, 2), c.to_float());
  EXPECT_TRUE(planar_floats(all, 3).empty());
  Grid h;
  h.dims = {2, 1, 1};
  Volume d = Volume::from_float(h, {1, 2});
  d.source = "small.nii";
  const std::vector<const Volume*> mixed = {&a, &d};
  EXPECT_ERROR_HAS(planar_floats(mixed), "planar layout: small.nii has 2 voxels", "has 3");
}

TEST(Volume, GridWorldAndDifference) {
  Grid a;
  a.dims = {2, 2, 2};
  a.spacing = {1, 1, 1};
  a.affine = affine_from_spacing({1, 1, 1});
  a.affine[3] = 10;
  auto w = a.world(1, 2, 3);
  EXPECT_EQ(w, (std::array<double, 3>{11, 2, 3}));
  Grid b = a;
  std::string what;
  EXPECT_EQ(grid_difference(a, b, &what), 0.0);
  b.spacing[2] = 1.5, b.affine[10] = 1.5;
  EXPECT_DOUBLE_EQ(grid_difference(a, b, &what), 0.5);
  EXPECT_EQ(what, "spacing differs by 0.5 mm (1x1x1 vs 1x1x1.5)");
  b = a, b.affine[7] = 3;
  EXPECT_DOUBLE_EQ(grid_difference(a, b, &what), 3.0);
  EXPECT_NE(what.find("affine differs by 3 mm"), std::string::npos) << what;
  b.dims = {2, 2, 3};
  EXPECT_TRUE(std::isinf(grid_difference(a, b, &what)));
  EXPECT_EQ(what, "dims differ (2x2x2 vs 2x2x3)");
}

// --- NIfTI round trips ---------------------------------------------------------------------

TEST(Nifti, RoundTripEveryTypeBothCompressions) {
  const std::string dir = scratch_dir();
  int k = 0;
  for (DataType t : {DataType::U8, DataType::I16, DataType::U16, DataType::I32, DataType::F32}) {
    for (const char* ext : {".nii", ".nii.gz"}) {
      SCOPED_TRACE(std::string(type_name(t)) + ext);
      const bool flipped = (k++ % 2) == 1;
      const Volume v = make_volume(t, flipped);
      const std::string path = dir + "/v_" + type_name(t) + ext;
      write_nifti(path, v);
      const Volume r = read_nifti(path);
      EXPECT_EQ(r.source, path);
      EXPECT_EQ(r.type, t);
      EXPECT_EQ(r.grid.dims, v.grid.dims);
      for (int i = 0; i < 3; ++i) EXPECT_NEAR(r.grid.spacing[i], v.grid.spacing[i], 1e-6);
      expect_affine_near(r.grid.affine, v.grid.affine, 1e-5);
      EXPECT_DOUBLE_EQ(r.scl_slope, 0.5);
      EXPECT_DOUBLE_EQ(r.scl_inter, -3);
      EXPECT_EQ(r.bytes, v.bytes);
      EXPECT_EQ(r.to_float(), v.to_float());
      if (std::string(ext) == ".nii") {
        EXPECT_EQ(fs::file_size(path), 352 + v.bytes.size());
      }
    }
  }
  // Nothing but the outputs: no temporaries left beside them.
  EXPECT_EQ(std::distance(fs::directory_iterator(dir), fs::directory_iterator()), 10);
}

TEST(Nifti, QformWrittenWithSform) {
  // Hide the sform: the reader falls back to the qform, which must give the same affine.
  const std::string path = scratch_dir() + "/q.nii";
  for (bool flipped : {false, true}) {
    const Volume v = make_volume(DataType::I16, flipped);
    write_nifti(path, v);
    patch<int16_t>(path, kSformCode, 0);
    expect_affine_near(read_nifti(path).grid.affine, v.grid.affine, 1e-4);
  }
}

TEST(Nifti, AffineRuleSformThenQformThenSpacing) {
  const std::string path = scratch_dir() + "/rule.nii";
  const Volume v = make_volume(DataType::U8, false);
  write_nifti(path, v);
  // Move the sform's x translation: with sform_code > 0 the sform wins over the qform.
  patch<float>(path, kSrowX + 12, -80.0f);
  Affine expect = v.grid.affine;
  expect[3] = -80;
  expect_affine_near(read_nifti(path).grid.affine, expect, 1e-5);
  patch<int16_t>(path, kSformCode, 0);
  expect_affine_near(read_nifti(path).grid.affine, v.grid.affine, 1e-4);
  patch<int16_t>(path, kQformCode, 0);
  expect_affine_near(read_nifti(path).grid.affine, affine_from_spacing(v.grid.spacing), 1e-6);
}

TEST(Nifti, Write4dFramesInOrder) {
  const std::string path = scratch_dir() + "/frames.nii";
  std::vector<Volume> frames;
  for (int f = 0; f < 3; ++f) {
    Volume v = make_volume(DataType::F32, false);
    for (size_t i = 0; i < v.bytes.size(); ++i) v.bytes[i] ^= uint8_t(f);  // distinct frames
    frames.push_back(v);
  }
  write_nifti_4d(path, frames);
  EXPECT_EQ(fs::file_size(path), 352 + 3 * frames[0].bytes.size());
  // The voxels, read back as one raw block after the header, are the frames in order.
  RawSpec spec;
  spec.dims = {5, 4, 9};
  spec.type = DataType::F32;
  spec.header_bytes = 352;
  const Volume all = read_raw(path, spec);
  for (int f = 0; f < 3; ++f) {
    const size_t n = frames[f].bytes.size();
    EXPECT_TRUE(
        std::equal(frames[f].bytes.begin(), frames[f].bytes.end(), all.bytes.begin() + f * n));
  }
  // A real 4D file is not a volume for read_nifti.
  EXPECT_ERROR_HAS(read_nifti(path), path, "4D", "3 volumes", "5x4x3x3");
  frames[1].grid.spacing[0] = 9;
  EXPECT_ERROR_HAS(write_nifti_4d(path, frames), path, "frame 1");
}

TEST(Nifti, WriteRejectsBadInputAndLeavesNothing) {
  const std::string dir = scratch_dir();
  Volume v = make_volume(DataType::U8, false);
  v.bytes.pop_back();
  EXPECT_ERROR_HAS(write_nifti(dir + "/short.nii", v), dir + "/short.nii", "bytes");
  EXPECT_ERROR_HAS(write_nifti(dir + "/no/such/dir/a.nii", make_volume(DataType::U8, false)),
                   "does not exist");
  EXPECT_ERROR_HAS(write_nifti(dir + "/a.img", make_volume(DataType::U8, false)), ".nii");
  EXPECT_TRUE(fs::is_empty(dir));
}

// --- damaged NIfTI files -------------------------------------------------------------------

TEST(NiftiErrors, TruncatedFileNamesPathAndSizes) {
  const std::string path = scratch_dir() + "/trunc.nii";
  write_nifti(path, make_volume(DataType::I16, false));  // 60 voxels of i16
  fs::resize_file(path, 300);
  EXPECT_ERROR_HAS(read_nifti(path), path, "not a NIfTI file", "file is 300 bytes");
  write_nifti(path, make_volume(DataType::I16, false));
  fs::resize_file(path, 400);
  EXPECT_ERROR_HAS(read_nifti(path),
                   path + ": file is 400 bytes, header says dims 5x4x3 of i16 need 120 + 352");
}

TEST(NiftiErrors, TruncatedGzip) {
  const std::string path = scratch_dir() + "/trunc.nii.gz";
  // Noise-like data so that the compressed stream is long enough to cut inside the voxels.
  Grid g;
  g.dims = {64, 64, 16};
  std::vector<float> v(size_t(g.voxels()));
  uint32_t s = 1;
  for (float& x : v) x = float((s = s * 1664525u + 1013904223u) >> 8);
  write_nifti(path, Volume::from_float(g, v));
  fs::resize_file(path, fs::file_size(path) / 2);
  EXPECT_ERROR_HAS(read_nifti(path), path, "truncated or corrupt", "64x64x16 of f32");
}

TEST(NiftiErrors, WrongVoxOffset) {
  const std::string path = scratch_dir() + "/off.nii";
  write_nifti(path, make_volume(DataType::U8, false));
  patch<float>(path, kVoxOffset, 4096.0f);
  EXPECT_ERROR_HAS(read_nifti(path), path, "file is 412 bytes", "need 60 + 4096");
  patch<float>(path, kVoxOffset, 0.0f);
  EXPECT_ERROR_HAS(read_nifti(path), path, "vox_offset 0", "inside the 348-byte header");
}

TEST(NiftiErrors, DimsOverflowAndAbsurd) {
  const std::string path = scratch_dir() + "/dims.nii";
  write_nifti(path, make_volume(DataType::U8, false));
  patch<int16_t>(path, kDim, 7);
  for (int i = 1; i <= 7; ++i) patch<int16_t>(path, kDim + 2 * i, 32767);
  EXPECT_ERROR_HAS(read_nifti(path), path, "32767x32767x32767x32767x32767x32767x32767",
                   "overflows int64");
  patch<int16_t>(path, kDim, 3);
  EXPECT_ERROR_HAS(read_nifti(path), path, "32767x32767x32767", "2^34");
  patch<int16_t>(path, kDim + 2, 0);
  EXPECT_ERROR_HAS(read_nifti(path), path, "at least 1");
  patch<int16_t>(path, kDim, 9);
  EXPECT_ERROR_HAS(read_nifti(path), path, "dim[0] is 9");
}

// Found by fuzz_nifti_header's design review: a float vox_offset beyond int64 (or NaN) was
// converted unchecked (undefined behaviour) before the header was refused.
TEST(NiftiErrors, VoxOffsetBeyondAnyFileOrNotANumber) {
  const std::string path = scratch_dir() + "/off.nii";
  write_nifti(path, make_volume(DataType::U8, false));
  patch<float>(path, kVoxOffset, 1e30f);
  EXPECT_ERROR_HAS(read_nifti(path), path, "vox_offset 1000000015047466219876688855040",
                   "not a usable byte offset");
  patch<float>(path, kVoxOffset, NAN);
  EXPECT_ERROR_HAS(read_nifti(path), path, "vox_offset nan", "not a usable byte offset");
  patch<float>(path, kVoxOffset, -1e20f);
  EXPECT_ERROR_HAS(read_nifti(path), path, "not a usable byte offset");
}

// A small .nii.gz whose header states 2048^3 u8 (8 GiB, under the 2^34-voxel limit) is refused
// before nifti_clib allocates the voxels: deflate cannot expand a few hundred bytes that far.
TEST(NiftiErrors, HugeDimsInASmallGzipAreRefusedBeforeAllocating) {
  const std::string dir = scratch_dir();
  write_nifti(dir + "/plain.nii", make_volume(DataType::U8, false));
  for (int i = 1; i <= 3; ++i) patch<int16_t>(dir + "/plain.nii", kDim + 2 * i, 2048);
  std::ifstream in(dir + "/plain.nii", std::ios::binary);
  const std::string bytes((std::istreambuf_iterator<char>(in)), {});
  const std::string path = dir + "/huge.nii.gz";
  gzFile f = gzopen(path.c_str(), "wb");
  ASSERT_NE(f, nullptr);
  ASSERT_EQ(gzwrite(f, bytes.data(), unsigned(bytes.size())), int(bytes.size()));
  gzclose(f);
  EXPECT_ERROR_HAS(read_nifti(path), path, "compressed file of", "cannot hold the data",
                   "2048x2048x2048 of u8 need 8589934592 + 352");
}

TEST(NiftiErrors, MissingGarbageAndUnsupportedType) {
  const std::string dir = scratch_dir();
  EXPECT_ERROR_HAS(read_nifti(dir + "/none.nii"), dir + "/none.nii: no such file");
  const std::string junk = dir + "/junk.nii";
  const std::string text(1000, 'x');
  write_file(junk, text.data(), text.size());
  EXPECT_ERROR_HAS(read_nifti(junk), junk, "not a NIfTI file");
  // RGB24 is outside what voxfuse reads.
  const std::string rgb = dir + "/rgb.nii";
  write_nifti(rgb, make_volume(DataType::U8, false));
  patch<int16_t>(rgb, 70, 128);
  patch<int16_t>(rgb, 72, 24);
  EXPECT_ERROR_HAS(read_nifti(rgb), rgb, "RGB24", "not supported");
}

// Builds a NIfTI-2 file by hand (big-endian when asked) holding u16 and float64 data.
namespace {

template <class T>
void put(std::vector<uint8_t>& buf, size_t off, T v, bool be) {
  std::memcpy(&buf[off], &v, sizeof v);
  if (be) std::reverse(buf.begin() + off, buf.begin() + off + sizeof v);
}

std::string write_nifti2(const std::string& path, bool be, int16_t datatype, int elem,
                         const std::vector<double>& values) {
  std::vector<uint8_t> buf(544 + values.size() * elem, 0);
  put<int32_t>(buf, 0, 540, be);
  std::memcpy(&buf[4], "n+2\0\r\n\032\n", 8);
  put<int16_t>(buf, 12, datatype, be);
  put<int16_t>(buf, 14, int16_t(8 * elem), be);
  const int64_t dim[8] = {3, 3, 2, 2, 1, 1, 1, 1};
  for (int i = 0; i < 8; ++i) put<int64_t>(buf, 16 + 8 * i, dim[i], be);
  const double pix[8] = {1, 0.8, 0.9, 3, 1, 1, 1, 1};
  for (int i = 0; i < 8; ++i) put<double>(buf, 104 + 8 * i, pix[i], be);
  put<int64_t>(buf, 168, 544, be);
  put<double>(buf, 176, 0.25, be);  // scl_slope
  put<double>(buf, 184, 10, be);    // scl_inter
  put<int32_t>(buf, 348, 2, be);    // sform_code ALIGNED
  const double srow[12] = {-0.8, 0, 0, 12.5, 0, 0.9, 0, -7, 0, 0, 3, 1.25};
  for (int i = 0; i < 12; ++i) put<double>(buf, 400 + 8 * i, srow[i], be);
  put<int32_t>(buf, 500, 2, be);  // mm
  for (size_t i = 0; i < values.size(); ++i) {
    if (elem == 2) put<uint16_t>(buf, 544 + 2 * i, uint16_t(values[i]), be);
    if (elem == 8) put<double>(buf, 544 + 8 * i, values[i], be);
  }
  write_file(path, buf.data(), buf.size());
  return path;
}

}  // namespace

TEST(Nifti, Nifti2BothEndiansAndConversions) {
  const std::string dir = scratch_dir();
  std::vector<double> vals(12);
  std::iota(vals.begin(), vals.end(), 60000.0);
  for (bool be : {false, true}) {
    SCOPED_TRACE(be ? "big-endian" : "little-endian");
    const Volume u = read_nifti(write_nifti2(dir + "/u16.nii", be, 512, 2, vals));
    EXPECT_EQ(u.type, DataType::U16);
    EXPECT_EQ(u.grid.dims, (std::array<int64_t, 3>{3, 2, 2}));
    EXPECT_NEAR(u.grid.spacing[1], 0.9, 1e-12);
    expect_affine_near(u.grid.affine, {-0.8, 0, 0, 12.5, 0, 0.9, 0, -7, 0, 0, 3, 1.25, 0, 0, 0, 1},
                       1e-12);
    EXPECT_FLOAT_EQ(u.value(5), float(60005 * 0.25 + 10));
    // float64 is narrowed to f32, keeping the scaling.
    std::vector<double> fv = {0.5, -1.25, 1e10, 3, 4, 5, 6, 7, 8, 9, 10, 11};
    const Volume f = read_nifti(write_nifti2(dir + "/f64.nii", be, 64, 8, fv));
    EXPECT_EQ(f.type, DataType::F32);
    EXPECT_FLOAT_EQ(f.value(1), float(-1.25 * 0.25 + 10));
    EXPECT_FLOAT_EQ(f.value(2), float(1e10 * 0.25 + 10));
  }
  // A file cut short of its data is caught before reading.
  const std::string cut = write_nifti2(dir + "/cut.nii", false, 512, 2, vals);
  fs::resize_file(cut, 560);
  EXPECT_ERROR_HAS(read_nifti(cut),
                   cut + ": file is 560 bytes, header says dims 3x2x2 of u16 need 24 + 544");
}

// Found by fuzz_nifti_header (seed crash_n2_huge_dim0): NIfTI-2's int64 dim[0] of
// 0x0021000000000003 was narrowed to 3 and passed, then overran nifti_clib's stack.
TEST(NiftiErrors, Nifti2HugeDim0) {
  const std::string dir = scratch_dir();
  const std::string path = write_nifti2(dir + "/dim0.nii", false, 512, 2, std::vector<double>(12));
  patch<int64_t>(path, 16, int64_t(0x0021000000000003));
  EXPECT_ERROR_HAS(read_nifti(path), path, "dim[0] is 9288674231451651", "expected 1 to 7");
  patch<int64_t>(path, 16, -1);
  EXPECT_ERROR_HAS(read_nifti(path), path, "dim[0] is -1");
}

// NIfTI-2's int64 vox_offset near 2^63 would overflow offset + data size: refused first.
TEST(NiftiErrors, Nifti2VoxOffsetBeyondAnyFile) {
  const std::string dir = scratch_dir();
  std::vector<double> vals(12, 1.0);
  const std::string path = write_nifti2(dir + "/off.nii", false, 512, 2, vals);
  patch<int64_t>(path, 168, int64_t(1) << 62);  // vox_offset: after dim, intent_p*, pixdim
  EXPECT_ERROR_HAS(read_nifti(path), path, "vox_offset 4611686018427387904",
                   "not a usable byte offset");
  patch<int64_t>(path, 168, INT64_MAX);
  EXPECT_ERROR_HAS(read_nifti(path), path, "not a usable byte offset");
}

// --- real data vs nibabel ------------------------------------------------------------------

// Figures from nibabel 5.0.0 (numpy 1.24.2): np.float64 sum of img.get_fdata(), the stored
// (unscaled) sum, img.shape, get_fdata() at fixed [x, y, z], and img.affine (which is the
// sform when sform_code > 0, else the qform: the rule voxfuse follows).
namespace {

struct Recorded {
  const char* file;
  std::array<int64_t, 3> dims;
  DataType type;
  double scaled_sum;
  double stored_sum;
  std::vector<std::pair<std::array<int64_t, 3>, double>> voxels;
  Affine affine;
};

const Affine kMni2mm = {-2, 0, 0, 90, 0, 2, 0, -126, 0, 0, 2, -72, 0, 0, 0, 1};

const std::vector<Recorded>& recorded() {
  static const std::vector<Recorded> r = {
      // Big-endian uint8 with scl_slope 1/255 (toolbox_OldSeg).
      {"icbm152_avg152/toolbox_OldSeg/csf.nii",
       {91, 109, 91},
       DataType::U8,
       41583.567165092099,
       10603809,
       {{{45, 54, 45}, 0.31764707760885358},
        {{30, 54, 30}, 0.066666670609265566},
        {{60, 36, 45}, 0.0039215688593685627},
        {{42, 64, 44}, 0.9882353525608778}},
       kMni2mm},
      {"icbm152_avg152/toolbox_OldSeg/grey.nii",
       {91, 109, 91},
       DataType::U8,
       115523.23428290663,
       29458423,
       {{{45, 54, 45}, 0.38039217935875058},
        {{30, 54, 30}, 0.71372553240507841},
        {{60, 36, 45}, 0.015686275437474251},
        {{54, 60, 26}, 0.97647064598277211}},
       kMni2mm},
      {"icbm152_avg152/toolbox_OldSeg/white.nii",
       {91, 109, 91},
       DataType::U8,
       88808.28760497272,
       22646112,
       {{{45, 54, 45}, 0.30196080217137933},
        {{30, 54, 30}, 0.21960785612463951},
        {{60, 36, 45}, 0.98039221484214067},
        {{24, 54, 50}, 0.99607849027961493}},
       kMni2mm},
      // Little-endian counterpart with the same scaling.
      {"icbm152_avg152/canonical/avg152T1.nii",
       {91, 109, 91},
       DataType::U8,
       247291.50482064579,
       63059330,
       {{{45, 54, 45}, 0.47450983198359609},
        {{30, 54, 30}, 0.53333336487412453},
        {{60, 36, 45}, 0.74117651442065835},
        {{77, 76, 14}, 1.0000000591389835}},
       kMni2mm},
      // SRI24: int16, .nii.gz, 240x240x155x1, sform only (code 1), scl_slope 0 in the file.
      {"sri24/spgr.nii.gz",
       {240, 240, 155},
       DataType::I16,
       765677533,
       765677533,
       {{{120, 120, 77}, 304}, {{80, 120, 51}, 752}, {{160, 80, 77}, 442}, {{108, 185, 80}, 864}},
       {-1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1}},
      // ISLES: float32 with qform_code 2 and sform_code 1; nibabel's affine is the sform.
      {"isles2015/_demo_stroke_20161027/t1c_bias.nii",
       {96, 110, 72},
       DataType::F32,
       986790635.01957703,
       986790635.01957703,
       {{{48, 55, 36}, 5447.546875},
        {{32, 55, 24}, 6223.19140625},
        {{64, 36, 36}, 5663.380859375},
        {{36, 22, 18}, 14996.92578125}},
       {2, 0, 0, 0, 0, 2, 0, -218, 0, 0, 2, 0, 0, 0, 0, 1}},
  };
  return r;
}

void check_recorded(const Recorded& rec, const std::string& root) {
  SCOPED_TRACE(rec.file);
  const Volume v = read_volume(root + "/" + rec.file);
  EXPECT_EQ(v.grid.dims, rec.dims);
  EXPECT_EQ(v.type, rec.type);
  const double spacing = rec.affine[5];
  for (int i = 0; i < 3; ++i) EXPECT_DOUBLE_EQ(v.grid.spacing[i], spacing);
  expect_affine_near(v.grid.affine, rec.affine, 1e-6);
  // Scaled floats differ from nibabel's float64 by float rounding only (~6e-8 relative).
  EXPECT_TRUE((Tolerance{1e-6, 1e-7}.ok(sum_of(v), rec.scaled_sum)))
      << sum_of(v) << " vs " << rec.scaled_sum;
  Volume unscaled = v;
  unscaled.scl_slope = 1, unscaled.scl_inter = 0;
  EXPECT_TRUE((Tolerance{1e-3, 1e-12}.ok(sum_of(unscaled), rec.stored_sum)));
  for (const auto& [xyz, value] : rec.voxels) {
    const float got = v.value(v.grid.index(xyz[0], xyz[1], xyz[2]));
    EXPECT_TRUE((Tolerance{1e-7, 1e-7}.ok(got, value)))
        << "[" << xyz[0] << "," << xyz[1] << "," << xyz[2] << "] " << got << " vs " << value;
  }
}

}  // namespace

TEST(RealData, BigEndianOldSegMatchesNibabel) {
  VOXFUSE_REQUIRE_DATA("icbm152_avg152/toolbox_OldSeg");
  for (int i = 0; i < 3; ++i) check_recorded(recorded()[i], data_root);
}

TEST(RealData, LittleEndianCanonicalMatchesNibabel) {
  VOXFUSE_REQUIRE_DATA("icbm152_avg152/canonical");
  check_recorded(recorded()[3], data_root);
}

TEST(RealData, Sri24SformOnly4dx1MatchesNibabel) {
  VOXFUSE_REQUIRE_DATA("sri24/spgr.nii.gz");
  check_recorded(recorded()[4], data_root);
}

TEST(RealData, IslesFloatSformMatchesNibabel) {
  VOXFUSE_REQUIRE_DATA("isles2015/_demo_stroke_20161027/t1c_bias.nii");
  check_recorded(recorded()[5], data_root);
}

TEST(RealData, RewrittenSri24ReadsTheSame) {
  VOXFUSE_REQUIRE_DATA("sri24/spgr.nii.gz");
  const Volume v = read_nifti(data_root + "/sri24/spgr.nii.gz");
  const std::string out = scratch_dir() + "/spgr.nii.gz";
  write_nifti(out, v);
  const Volume r = read_nifti(out);
  EXPECT_EQ(r.bytes, v.bytes);
  expect_affine_near(r.grid.affine, v.grid.affine, 1e-9);
}

// --- raw volumes ---------------------------------------------------------------------------

TEST(Raw, ParseSpec) {
  RawSpec s = parse_raw_spec("91x109x91:u8:2x2x2:be");
  EXPECT_EQ(s.dims, (std::array<int64_t, 3>{91, 109, 91}));
  EXPECT_EQ(s.type, DataType::U8);
  EXPECT_EQ(s.spacing, (std::array<double, 3>{2, 2, 2}));
  EXPECT_TRUE(s.big_endian);
  s = parse_raw_spec("4x5x6:i16");
  EXPECT_EQ(s.spacing, (std::array<double, 3>{1, 1, 1}));
  EXPECT_FALSE(s.big_endian);
  s = parse_raw_spec("4x5x6:float32:le:0.5:skip=64");
  EXPECT_EQ(s.type, DataType::F32);
  EXPECT_EQ(s.spacing, (std::array<double, 3>{0.5, 0.5, 0.5}));
  EXPECT_EQ(s.header_bytes, 64u);
  EXPECT_ERROR_HAS(parse_raw_spec("91x109:u8"), "91x109", "NXxNYxNZ");
  EXPECT_ERROR_HAS(parse_raw_spec("91x109x0:u8"), "bad dimension \"0\"");
  EXPECT_ERROR_HAS(parse_raw_spec("4x4x4:q8"), "unknown type \"q8\"");
  EXPECT_ERROR_HAS(parse_raw_spec("4x4x4:u8:2x2"), "bad spacing");
  EXPECT_ERROR_HAS(parse_raw_spec("4x4x4"), "dims and type");
}

TEST(Raw, BrainwebT1MatchesRecordedSum) {
  VOXFUSE_REQUIRE_DATA("brainweb_mritc/t1.rawb.gz");
  // Sums from Python (gzip + numpy 1.24.2): t1 46980383, mask 229786 (the mask file has
  // trailing bytes after its gzip stream, which zlib ignores as gzip does).
  const Volume t1 =
      read_volume(data_root + "/brainweb_mritc/t1.rawb.gz", parse_raw_spec("91x109x91:u8:2x2x2"));
  EXPECT_EQ(t1.grid.spacing, (std::array<double, 3>{2, 2, 2}));
  EXPECT_EQ(sum_of(t1), 46980383.0);
  EXPECT_EQ(t1.value(t1.grid.index(45, 54, 45)), 47.0f);
  const Volume mask =
      read_raw(data_root + "/brainweb_mritc/mask.rawb.gz", parse_raw_spec("91x109x91:u8"));
  EXPECT_EQ(sum_of(mask), 229786.0);
}

TEST(Raw, WrongSizesAreErrors) {
  const std::string dir = scratch_dir();
  const std::vector<uint8_t> bytes(100, 7);
  write_file(dir + "/a.raw", bytes.data(), bytes.size());
  EXPECT_ERROR_HAS(read_raw(dir + "/a.raw", parse_raw_spec("5x5x5:u8")),
                   dir + "/a.raw: file is 100 bytes, layout 5x5x5 of u8 needs 125");
  EXPECT_ERROR_HAS(read_raw(dir + "/a.raw", parse_raw_spec("3x3x3:u8")), "file is 100 bytes");
  EXPECT_EQ(read_raw(dir + "/a.raw", parse_raw_spec("5x5x2:u16")).voxels(), 50);
  EXPECT_ERROR_HAS(read_raw(dir + "/a.raw", parse_raw_spec("100000x100000x100000:u8")), "2^34");
  // Compressed: too short and too long are caught while decompressing.
  const Volume v = read_raw(dir + "/a.raw", parse_raw_spec("10x10x1:u8"));
  write_nifti(dir + "/v.nii.gz", v);  // any gzip stream: 352 + 100 bytes inside
  EXPECT_ERROR_HAS(read_raw(dir + "/v.nii.gz", parse_raw_spec("10x10x10:u8")),
                   "decompressed data is 452 bytes", "needs 1000");
  EXPECT_ERROR_HAS(read_raw(dir + "/v.nii.gz", parse_raw_spec("10x10x1:u8")),
                   "decompressed data is 452 bytes", "check the dims");
  EXPECT_EQ(read_raw(dir + "/v.nii.gz", parse_raw_spec("10x10x1:u8:skip=352")).bytes, v.bytes);
  EXPECT_ERROR_HAS(read_raw(dir + "/none.raw", parse_raw_spec("1x1x1:u8")), "no such file");
}

TEST(Raw, BigEndianSwapped) {
  const std::string path = scratch_dir() + "/be.raw";
  const uint8_t be[8] = {0x01, 0x02, 0xff, 0xfe, 0x3f, 0x80, 0x00, 0x00};
  write_file(path, be, 8);
  const Volume be16 = read_raw(path, parse_raw_spec("4x1x1:i16:be"));
  EXPECT_EQ(be16.to_float(), (std::vector<float>{258, -2, 16256, 0}));
  const Volume le16 = read_raw(path, parse_raw_spec("4x1x1:i16:le"));
  EXPECT_EQ(le16.to_float(), (std::vector<float>{513, -257, -32705, 0}));
  EXPECT_EQ(read_raw(path, parse_raw_spec("1x1x1:f32:be:skip=4")).value(0), 1.0f);
}

TEST(Raw, SidecarFoundAndRead) {
  const std::string dir = scratch_dir();
  const std::vector<uint8_t> bytes(24, 1);
  write_file(dir + "/t1.rawb", bytes.data(), bytes.size());
  EXPECT_FALSE(find_raw_sidecar(dir + "/t1.rawb"));
  EXPECT_ERROR_HAS(read_volume(dir + "/t1.rawb"), dir + "/t1.rawb", "sidecar");
  std::ofstream(dir + "/t1.json")
      << R"({"dims":[2,3,2],"type":"u16","spacing":[1,2,3],"endian":"big"})";
  EXPECT_EQ(find_raw_sidecar(dir + "/t1.rawb"), dir + "/t1.json");
  const Volume v = read_volume(dir + "/t1.rawb");
  EXPECT_EQ(v.type, DataType::U16);
  EXPECT_EQ(v.grid.spacing, (std::array<double, 3>{1, 2, 3}));
  EXPECT_EQ(v.value(0), 257.0f);
  // FILE.json beats the stem's sidecar; bad sidecars name themselves.
  std::ofstream(dir + "/t1.rawb.json") << R"({"dims":[2,3],"type":"u8"})";
  EXPECT_EQ(find_raw_sidecar(dir + "/t1.rawb"), dir + "/t1.rawb.json");
  EXPECT_ERROR_HAS(read_volume(dir + "/t1.rawb"), dir + "/t1.rawb.json", "array of 3");
  std::ofstream(dir + "/t1.rawb.json") << "{not json";
  EXPECT_ERROR_HAS(read_raw_sidecar(dir + "/t1.rawb.json"), "invalid JSON");
  // An explicit spec wins over any sidecar.
  EXPECT_EQ(read_volume(dir + "/t1.rawb", parse_raw_spec("4x3x2:u8")).voxels(), 24);
}

TEST(Paths, Classification) {
  EXPECT_TRUE(is_nifti_path("a/b.nii"));
  EXPECT_TRUE(is_nifti_path("b.NII.GZ"));
  EXPECT_FALSE(is_nifti_path("b.raw"));
  EXPECT_TRUE(is_raw_path("t1.rawb.gz"));
  EXPECT_TRUE(is_raw_path("t1.raw"));
  EXPECT_FALSE(is_raw_path("t1.nii"));
  const std::string dir = scratch_dir();
  std::ofstream(dir + "/x.png") << "x";
  EXPECT_ERROR_HAS(read_volume(dir + "/x.png"), dir + "/x.png", "unknown file type");
}

// --- atomic writes and images --------------------------------------------------------------

TEST(Atomic, ThrowingWriterLeavesNothing) {
  const std::string dir = scratch_dir();
  const std::string target = dir + "/out.nii.gz";
  std::string seen;
  EXPECT_THROW(write_atomically(target,
                                [&](const std::string& tmp) {
                                  seen = tmp;
                                  std::ofstream(tmp) << "half";
                                  throw Error("writer failed");
                                }),
               Error);
  EXPECT_EQ(fs::path(seen).parent_path(), fs::path(dir));
  EXPECT_TRUE(seen.size() > 7 && seen.compare(seen.size() - 7, 7, ".nii.gz") == 0) << seen;
  EXPECT_TRUE(fs::is_empty(dir));
  // A successful writer: only the target remains, with the written content.
  write_atomically(target, [](const std::string& tmp) { std::ofstream(tmp) << "done"; });
  EXPECT_EQ(std::distance(fs::directory_iterator(dir), fs::directory_iterator()), 1);
  EXPECT_EQ(read_file(target).size(), 4u);
  // A failing write keeps the previous file intact.
  EXPECT_THROW(write_atomically(target, [](const std::string&) { throw Error("no"); }), Error);
  EXPECT_EQ(read_file(target).size(), 4u);
  EXPECT_ERROR_HAS(write_atomically(dir + "/x.txt", [](const std::string&) {}), "produced no file");
}

namespace {

volatile sig_atomic_t g_own_handler_ran = 0;
extern "C" void own_sigterm_handler(int) {
  g_own_handler_ran = 1;
}

// Runs child() in a forked process and returns its wait status.
template <class F>
int in_child(F&& child) {
  const pid_t pid = ::fork();
  if (pid == 0) ::_exit(child());
  int status = 0;
  ::waitpid(pid, &status, 0);
  return status;
}

}  // namespace

// A fatal signal while the temporary exists removes it, and the process still dies of that
// signal (so its parent sees the signal, not an exit status).
TEST(Atomic, FatalSignalRemovesTheTemporaryAndStillKills) {
  const std::string dir = scratch_dir();
  const int status = in_child([&] {
    struct sigaction now;
    ::sigaction(SIGTERM, nullptr, &now);
    if (now.sa_handler == SIG_IGN) return 77;  // inherited as ignored: stays ignored
    write_atomically(dir + "/first.txt", [](const std::string& tmp) { std::ofstream(tmp) << "1"; });
    write_atomically(dir + "/big.nii.gz", [](const std::string& tmp) {
      std::ofstream(tmp) << std::string(1 << 20, 'x');
      ::raise(SIGTERM);
    });
    return 0;  // not reached: SIGTERM kills
  });
  if (WIFEXITED(status) && WEXITSTATUS(status) == 77)
    GTEST_SKIP() << "SIGTERM is ignored in this process";
  EXPECT_TRUE(WIFSIGNALED(status) && WTERMSIG(status) == SIGTERM) << "wait status " << status;
  EXPECT_EQ(test::leftover_temporaries(dir), std::vector<std::string>{});
  EXPECT_TRUE(fs::exists(dir + "/first.txt"));
  EXPECT_FALSE(fs::exists(dir + "/big.nii.gz"));
}

// A program's own handler stays in charge: write_atomically never replaces it, and a write
// during which that handler runs completes normally.
TEST(Atomic, OwnSignalHandlerIsKept) {
  const std::string dir = scratch_dir();
  const int status = in_child([&] {
    struct sigaction own;
    std::memset(&own, 0, sizeof own);
    own.sa_handler = own_sigterm_handler;
    sigemptyset(&own.sa_mask);
    ::sigaction(SIGTERM, &own, nullptr);
    write_atomically(dir + "/out.txt", [](const std::string& tmp) {
      std::ofstream(tmp) << "done";
      ::raise(SIGTERM);
    });
    struct sigaction now;
    ::sigaction(SIGTERM, nullptr, &now);
    if (now.sa_handler != own_sigterm_handler) return 2;
    return g_own_handler_ran ? 0 : 3;
  });
  ASSERT_TRUE(WIFEXITED(status)) << "wait status " << status;
  EXPECT_EQ(WEXITSTATUS(status), 0) << "2: handler replaced, 3: handler not run";
  EXPECT_EQ(read_file(dir + "/out.txt").size(), 4u);
  EXPECT_EQ(test::leftover_temporaries(dir), std::vector<std::string>{});
}

namespace {

Image test_image(bool depth) {
  Image img;
  img.width = 7, img.height = 3;
  for (int i = 0; i < 7 * 3 * 4; ++i) img.rgba.push_back(float(i % 11) / 10.0f);
  img.rgba[0] = -1, img.rgba[1] = 2;  // clamped in 8/16-bit files
  if (depth)
    for (int i = 0; i < 7 * 3; ++i) img.depth.push_back(0.25f * i);
  return img;
}

}  // namespace

TEST(Image, PngTiffExrRoundTrip) {
  const std::string dir = scratch_dir();
  const Image img = test_image(true);
  struct Case {
    const char* name;
    double tol;
  };
  for (Case c : {Case{"a.png", 0.5 / 255}, Case{"a.tif", 0.5 / 65535}, Case{"a.exr", 0}}) {
    SCOPED_TRACE(c.name);
    write_image(dir + "/" + c.name, img);
    const Image r = read_image(dir + "/" + c.name);
    ASSERT_EQ(r.width, 7);
    ASSERT_EQ(r.height, 3);
    ASSERT_EQ(r.rgba.size(), img.rgba.size());
    for (size_t i = 0; i < r.rgba.size(); ++i) {
      const float want = c.tol > 0 ? std::clamp(img.rgba[i], 0.0f, 1.0f) : img.rgba[i];
      EXPECT_NEAR(r.rgba[i], want, c.tol + 1e-7) << i;
    }
    // Only EXR carries depth.
    if (std::string(c.name) == "a.exr") {
      EXPECT_EQ(r.depth, img.depth);
    } else {
      EXPECT_TRUE(r.depth.empty());
    }
  }
  EXPECT_EQ(std::distance(fs::directory_iterator(dir), fs::directory_iterator()), 3);
}

// A shared libvoxfuse loads OpenImageIO (and its ~260 libraries) from its image module only
// when an image is touched: a command that writes none never maps it.
bool open_image_io_mapped() {
  std::ifstream maps("/proc/self/maps");
  const std::string s((std::istreambuf_iterator<char>(maps)), std::istreambuf_iterator<char>());
  return s.find("libOpenImageIO") != std::string::npos;
}

TEST(Image, OpenImageIOLoadsWithTheFirstImageOnly) {
#if !VOXFUSE_TEST_IMAGE_MODULE
  GTEST_SKIP() << "this libvoxfuse has OpenImageIO linked in (static, sanitizer or fuzzing build)";
#endif
  // The command, through the loader's own account of the files it maps.
  const std::string dir = scratch_dir();
  const std::string log = dir + "/loader.txt";
  ASSERT_EQ(voxfuse::test::run("LD_DEBUG=files '" + std::string(VOXFUSE_CLI) +
                               "' --version > /dev/null 2> '" + log + "'"),
            0);
  std::ifstream in(log);
  const std::string files((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  EXPECT_NE(files.find("libvoxfuse.so"), std::string::npos) << "LD_DEBUG wrote no file list";
  EXPECT_EQ(files.find("libOpenImageIO"), std::string::npos);
  // This process: the first encoded image brings it in (run alone, as CTest runs each test).
  if (open_image_io_mapped()) GTEST_SKIP() << "an earlier test of this process loaded images";
  const std::vector<unsigned char> png = encode_png(test_image(false));
  ASSERT_GE(png.size(), 8u);
  EXPECT_EQ(std::string(png.begin() + 1, png.begin() + 4), "PNG");
  EXPECT_TRUE(open_image_io_mapped());
}

TEST(Image, BadInputsAreErrors) {
  const std::string dir = scratch_dir();
  Image img = test_image(false);
  EXPECT_ERROR_HAS(write_image(dir + "/a.bmp", img), "unsupported image type");
  img.rgba.pop_back();
  EXPECT_ERROR_HAS(write_image(dir + "/a.png", img), dir + "/a.png", "RGBA values");
  EXPECT_ERROR_HAS(write_image(dir + "/none/a.png", test_image(false)), "does not exist");
  EXPECT_ERROR_HAS(read_image(dir + "/missing.png"), dir + "/missing.png");
  EXPECT_TRUE(fs::is_empty(dir));
}

// Found by fuzz_nifti_header (seed 1): a small file with a huge vox_offset and an extension
// whose size field nifti_clib trusts because it lies below vox_offset; nifti_image_read then
// allocated the extension (731 MB) before the read failed. The file is too small for its own
// offset, which is now checked before nifti_clib reads anything but the raw header.
TEST(NiftiErrors, ExtensionBelowAnOffsetPastTheFile) {
  const std::string path = scratch_dir() + "/ext.nii";
  write_nifti(path, make_volume(DataType::U8, false));
  patch<float>(path, kVoxOffset, 1e9f);
  const unsigned char extender[4] = {1, 0, 0, 0};  // "extensions follow"
  const int32_t ext[2] = {0x2B000000, 4};          // esize (a multiple of 16), ecode
  {
    std::fstream f(path, std::ios::binary | std::ios::in | std::ios::out);
    f.seekp(348);
    f.write(reinterpret_cast<const char*>(extender), 4);
    f.write(reinterpret_cast<const char*>(ext), sizeof ext);
  }
#if VF_TRACK_MALLOC
  g_largest_malloc = 0;
#endif
  EXPECT_ERROR_HAS(read_nifti(path), path, "file is 412 bytes", "need 60 + 1000000000");
#if VF_TRACK_MALLOC
  EXPECT_LT(g_largest_malloc.load(), size_t(1) << 20) << "nifti_clib allocated the extension";
#endif
}

// Found by fuzz_nifti_header in CI (its crash input, 365 bytes, rebuilt from its non-zero
// bytes): a header without the NIfTI magic at 344, which nifti_clib reads as ANALYZE 7.5, with
// dims 1073x1024x1024 int8 and a float vox_offset of 2^33. nifti_clib turns that offset into
// INT_MIN, so offset + data looked smaller than the file and the load allocated the stated
// 1.1 GB before failing. Refused before any voxel memory now.
TEST(NiftiErrors, VoxOffsetBeyondNiftiClibsInt) {
  const std::string path = scratch_dir() + "/bigoff.nii";
  std::vector<unsigned char> bytes(365, 0);
  const std::pair<int, int> nonzero[] = {
      {0, 0x5c},   {1, 0x01},   {38, 0x72},  {40, 0x03},  {42, 0x31},  {43, 0x04},  {45, 0x04},
      {47, 0x04},  {49, 0x01},  {51, 0x01},  {53, 0x01},  {55, 0x01},  {71, 0x01},  {73, 0x01},
      {82, 0x2a},  {88, 0x40},  {92, 0x40},  {111, 0x50}, {112, 0xbc}, {113, 0x71}, {114, 0x4b},
      {115, 0x9f}, {116, 0x3b}, {124, 0x0a}, {138, 0x79}, {139, 0x79}, {140, 0x79}, {141, 0x79},
      {142, 0x79}, {143, 0x5a}, {144, 0x79}, {145, 0x79}, {146, 0x79}, {147, 0x79}, {148, 0x79},
      {149, 0x79}, {150, 0x79}, {151, 0x79}, {152, 0x79}, {153, 0x79}, {155, 0x40}, {164, 0x4e},
      {165, 0x49}, {166, 0x46}, {167, 0x54}, {168, 0x49}, {169, 0x2d}, {181, 0x04}, {196, 0xff},
      {232, 0x01}, {234, 0x01}, {243, 0x2a}, {250, 0x80}, {251, 0x3f}, {293, 0x6e}, {294, 0x2b},
      {295, 0x31}, {340, 0xfd}, {342, 0x10}};
  for (const auto& [at, value] : nonzero) bytes[at] = static_cast<unsigned char>(value);
  std::ofstream(path, std::ios::binary)
      .write(reinterpret_cast<const char*>(bytes.data()), std::streamsize(bytes.size()));
  EXPECT_ERROR_HAS(read_nifti(path), path, "vox_offset", "out of range");
}

// --- Silent wrong data: the reader refuses or reports, never guesses -------------------------

// X.nii.gz is read from itself even when X.nii lies beside it (nifti_clib would take X.nii).
TEST(NiftiExact, TheFileNamedIsTheFileRead) {
  const std::string dir = scratch_dir();
  const Volume v = make_volume(DataType::I16, false);
  Volume other = v;
  std::fill(other.bytes.begin(), other.bytes.end(), uint8_t(0));
  write_nifti(dir + "/ch.nii.gz", v);
  write_nifti(dir + "/ch.nii", other);
  EXPECT_EQ(read_volume(dir + "/ch.nii.gz").bytes, v.bytes);
  EXPECT_EQ(read_volume(dir + "/ch.nii").bytes, other.bytes);
}

// NaN and inf floats are read as they are (nifti_clib sets them to 0) and counted.
TEST(NiftiExact, NonFiniteFloatsAreKeptAndCounted) {
  const std::string dir = scratch_dir();
  Volume v = make_volume(DataType::F32, false);
  v.scl_slope = 1, v.scl_inter = 0;
  std::vector<float> f = v.to_float();
  f[0] = NAN, f[5] = INFINITY, f[6] = -INFINITY;
  v = Volume::from_float(v.grid, f);
  for (const char* ext : {".nii", ".nii.gz"}) {
    write_nifti(dir + "/f" + ext, v);
    const Volume r = read_volume(dir + "/f" + ext);
    EXPECT_EQ(r.bytes, v.bytes) << ext;
    EXPECT_EQ(r.non_finite(), 3) << ext;
    const auto range = r.range();
    EXPECT_TRUE(std::isfinite(range[0]) && std::isfinite(range[1]));
  }
}

// Scaled values beyond float32 are refused (they became inf); so is float64 past it (the
// nibabel test writes that one).
TEST(NiftiExact, ScalingBeyondFloatIsRefused) {
  const std::string path = scratch_dir() + "/s.nii";
  Volume v = make_volume(DataType::I16, false);
  v.scl_slope = 1e38;
  v.scl_inter = 0;
  write_nifti(path, v);
  EXPECT_ERROR_HAS(read_nifti(path), path, "scl_slope 1e+38", "beyond the float32 range");
}

// A converted type is named, so `info` can say what the file holds.
TEST(NiftiExact, ConvertedTypesAreNamed) {
  const std::string path = scratch_dir() + "/i8.nii";
  write_nifti(path, make_volume(DataType::U8, false));
  patch<int16_t>(path, 70, 256);  // datatype: DT_INT8, same size as u8
  const Volume r = read_nifti(path);
  EXPECT_EQ(r.type, DataType::I16);
  EXPECT_EQ(r.stored_type, "int8");
  write_nifti(path, make_volume(DataType::U8, false));
  EXPECT_EQ(read_nifti(path).stored_type, "");
}

// Voxel sizes of 0 or NaN are refused where they define the grid (qform or pixdim), and
// taken from the sform where it does; NaN or singular affines are refused with the file.
TEST(NiftiExact, BadSpacingAndAffinesAreRefused) {
  const std::string path = scratch_dir() + "/g.nii";
  const Volume v = make_volume(DataType::I16, false);
  constexpr size_t kPixdim = 76;
  for (float bad : {0.0f, NAN}) {
    write_nifti(path, v);
    patch<float>(path, kPixdim + 4, bad);  // pixdim[1]
    const Volume s = read_nifti(path);     // the sform gives the size
    EXPECT_NEAR(s.grid.spacing[0], v.grid.spacing[0], 1e-5);
    patch<int16_t>(path, kSformCode, 0);
    EXPECT_ERROR_HAS(read_nifti(path), path, "pixdim[1]", "voxel sizes must be non-zero");
  }
  write_nifti(path, v);
  for (int c = 0; c < 4; ++c) patch<float>(path, kSrowX + 4 * c, 0.0f);
  EXPECT_ERROR_HAS(read_nifti(path), path, "the sform", "singular", "sform_code 1");
  write_nifti(path, v);
  patch<float>(path, kSrowX + 4, NAN);
  EXPECT_ERROR_HAS(read_nifti(path), path, "the sform", "NaN or inf");
}

// More than 4 dimensions are counted as such (a 6-D CIFTI file is not "4D").
TEST(NiftiExact, DimensionsAreCountedInMessages) {
  const std::string path = scratch_dir() + "/six.nii";
  write_nifti(path, make_volume(DataType::U8, false, {60, 1, 1}));
  const int16_t dims[8] = {6, 5, 4, 1, 1, 1, 3, 0};
  for (int i = 0; i < 8; ++i) patch<int16_t>(path, kDim + 2 * i, dims[i]);
  EXPECT_ERROR_HAS(read_nifti(path), path, "6D file with 3 volumes");
}

// The written qform is the sform's nearest rigid transform: the same without shear, and with
// shear agreeing at the grid's centre; the grid's xform codes are written as they are.
TEST(NiftiExact, QformIsTheNearestRigidTransformAndCodesAreKept) {
  const std::string path = scratch_dir() + "/q.nii";
  Volume v = make_volume(DataType::I16, false, {21, 17, 13});
  v.grid.sform_code = 4, v.grid.qform_code = 2;
  write_nifti(path, v);
  Volume r = read_nifti(path);
  EXPECT_EQ(r.grid.sform_code, 4);
  EXPECT_EQ(r.grid.qform_code, 2);
  patch<int16_t>(path, kSformCode, 0);
  expect_affine_near(read_nifti(path).grid.affine, v.grid.affine, 1e-4);
  // Shear: x gains 0.4 mm per voxel of y.
  v.grid.affine[1] += 0.4;
  write_nifti(path, v);
  patch<int16_t>(path, kSformCode, 0);
  const Grid q = read_nifti(path).grid;
  const auto a = q.world(10, 8, 6), b = v.grid.world(10, 8, 6);
  for (int i = 0; i < 3; ++i) EXPECT_NEAR(a[i], b[i], 1e-4) << "centre, axis " << i;
  // The error at the corners is half what agreeing at voxel 0 would give.
  double worst = 0;
  for (int c = 0; c < 8; ++c) {
    const double x = c & 1 ? 20 : 0, y = c & 2 ? 16 : 0, z = c & 4 ? 12 : 0;
    const auto p = q.world(x, y, z), s = v.grid.world(x, y, z);
    for (int i = 0; i < 3; ++i) worst = std::max(worst, std::fabs(p[i] - s[i]));
  }
  EXPECT_LT(worst, 0.4 * 16 * 0.75);
  // Codes 0 / 0 with an affine beyond pixdim: kept as a scanner-frame sform.
  v = make_volume(DataType::I16, false);
  v.grid.sform_code = v.grid.qform_code = 0;
  write_nifti(path, v);
  r = read_nifti(path);
  EXPECT_EQ(r.grid.sform_code, 1);
  expect_affine_near(r.grid.affine, v.grid.affine, 1e-5);
}

// .nii.gz files are written as several gzip members (8 MiB chunks compressed in parallel):
// one valid gzip stream, read back exactly by zlib (our reader, gzip -t) across the chunks.
TEST(NiftiWrite, LargeGzipFilesSpanSeveralMembersAndReadBack) {
  const std::string path = scratch_dir() + "/large.nii.gz";
  Grid g;
  g.dims = {160, 150, 100};  // 9.6 MB of float: two chunks and a half
  std::vector<float> f(size_t(g.voxels()));
  for (size_t i = 0; i < f.size(); ++i) f[i] = float(std::sin(0.001 * double(i)) * 1000.0);
  const Volume v = Volume::from_float(g, f);
  write_nifti(path, v);
  EXPECT_LT(fs::file_size(path), v.bytes.size());
  EXPECT_EQ(read_nifti(path).bytes, v.bytes);
  EXPECT_EQ(std::system(("gzip -t " + path).c_str()), 0);
}
