// A scalar volume on a grid: dims, spacing, voxel-to-world affine, native data type and
// intensity scaling. The common currency of io, study and every later stage.
#pragma once

#include <array>
#include <cstddef>
#include <cstdint>
#include <string>
#include <vector>

namespace voxfuse {

enum class DataType { U8, I16, U16, I32, F32 };

/// "u8", "i16", "u16", "i32", "f32".
const char* type_name(DataType t);
/// Parses a type name (also accepts uint8, int16, uint16, int32, float32, float); throws Error.
DataType parse_type(const std::string& name);
size_t type_size(DataType t);

/// 4x4 row-major voxel-index-to-world (mm) matrix; the last row is 0 0 0 1.
using Affine = std::array<double, 16>;
Affine affine_from_spacing(const std::array<double, 3>& spacing);

/// The sampling grid shared by every channel of a study.
struct Grid {
  std::array<int64_t, 3> dims = {0, 0, 0};                           ///< x fastest
  std::array<double, 3> spacing = {1, 1, 1};                         ///< mm
  Affine affine = {1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1};  ///< identity
  /// NIfTI xform codes of the world frame (1 scanner, 2 aligned, 3 Talairach, 4 MNI, 5
  /// template; 0 unknown). A file's codes travel with its grid into every output on it: the
  /// sform is `affine` with sform_code, the qform its nearest rigid form (see write_nifti)
  /// with qform_code. Alignment checks ignore them.
  int sform_code = 1, qform_code = 1;

  int64_t voxels() const { return dims[0] * dims[1] * dims[2]; }
  int64_t index(int64_t x, int64_t y, int64_t z) const { return x + dims[0] * (y + dims[1] * z); }
  /// World position (mm) of the centre of voxel (i, j, k), through the affine.
  std::array<double, 3> world(double i, double j, double k) const;
};

/// Why an affine cannot map voxels to the world ("holds NaN or inf", "is singular"), or
/// nullptr when it can: finite, and its 3x3 part of determinant at least 1e-9 of the product
/// of its column lengths.
const char* affine_fault(const Affine& a);

/// The largest |difference| between two grids' spacings and affines (mm), or +inf when
/// their dims differ. Used for study alignment checks.
double grid_difference(const Grid& a, const Grid& b, std::string* what = nullptr);

struct Volume {
  Grid grid;
  DataType type = DataType::F32;
  double scl_slope = 1.0;  ///< value = stored * slope + inter (slope 0 in a file means 1)
  double scl_inter = 0.0;
  std::vector<uint8_t> bytes;  ///< voxels() * type_size(type), host byte order
  std::string source;          ///< file it came from, for messages
  std::string stored_type;     ///< the file's own data type when it was converted ("int8")

  int64_t voxels() const { return grid.voxels(); }
  /// Scaled value of voxel i.
  float value(int64_t i) const;
  /// All scaled values as floats.
  std::vector<float> to_float() const;
  /// min and max finite scaled value ({0, 0} when there is none).
  std::array<float, 2> range() const;
  /// Voxels whose scaled value is NaN or +-inf.
  int64_t non_finite() const;

  /// A float volume on grid holding values (copied).
  static Volume from_float(const Grid& grid, const std::vector<float>& values);
  /// A volume of type t holding values rounded and clamped to t's range (slope 1, inter 0).
  static Volume from_float_as(const Grid& grid, const std::vector<float>& values, DataType t);
};

/// The planar layout the renderers (VolumeRenderer, SliceRenderer) take for several properties:
/// the volumes' scaled values as floats, one volume after the other (volume k's voxel i at
/// k * voxels + i). Throws Error naming the volume when the voxel counts differ.
std::vector<float> planar_floats(const std::vector<const Volume*>& volumes);
/// planar_floats of volumes[first .. first + count) (count clipped to the end).
std::vector<float> planar_floats(const std::vector<Volume>& volumes, size_t first = 0,
                                 size_t count = size_t(-1));

/// `values` itself when every value is finite; else a copy in `scratch` with each NaN or +-inf
/// set to 0, after the one-line warning "WHAT: N non-finite voxel value(s) (NaN or inf) set
/// to 0" — how the renderers draw such voxels (empty), so no pixel becomes NaN.
const std::vector<float>& zero_non_finite(const std::vector<float>& values,
                                          std::vector<float>& scratch, const std::string& what);

}  // namespace voxfuse
