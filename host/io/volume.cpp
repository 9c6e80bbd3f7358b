// Volume, Grid and DataType basics: type names, affines, grid comparison, scaled access.
#include "voxfuse/volume.hpp"

#include <algorithm>
#include <cctype>
#include <cmath>
#include <cstring>
#include <limits>

#include "io_util.hpp"
#include "voxfuse/errors.hpp"

namespace voxfuse {

using io_detail::num;

// --- Data types: names as used in specs and messages, and sizes ---
const char* type_name(DataType t) {
  switch (t) {
    case DataType::U8:
      return "u8";
    case DataType::I16:
      return "i16";
    case DataType::U16:
      return "u16";
    case DataType::I32:
      return "i32";
    case DataType::F32:
      return "f32";
  }
  return "?";
}

// Case-insensitive; the long names are what sidecars and other tools tend to write.
DataType parse_type(const std::string& name) {
  std::string s = name;
  std::transform(s.begin(), s.end(), s.begin(), [](unsigned char c) { return std::tolower(c); });
  if (s == "u8" || s == "uint8") return DataType::U8;
  if (s == "i16" || s == "int16") return DataType::I16;
  if (s == "u16" || s == "uint16") return DataType::U16;
  if (s == "i32" || s == "int32") return DataType::I32;
  if (s == "f32" || s == "float32" || s == "float") return DataType::F32;
  throw Error("data type \"" + name + "\": unknown (expected u8, i16, u16, i32 or f32)");
}

size_t type_size(DataType t) {
  switch (t) {
    case DataType::U8:
      return 1;
    case DataType::I16:
    case DataType::U16:
      return 2;
    case DataType::I32:
    case DataType::F32:
      return 4;
  }
  return 0;
}

// --- Grids ---
// An axis-aligned grid with voxel (0,0,0) at the world origin.
Affine affine_from_spacing(const std::array<double, 3>& spacing) {
  return {spacing[0], 0, 0, 0, 0, spacing[1], 0, 0, 0, 0, spacing[2], 0, 0, 0, 0, 1};
}

// Row r of the affine applied to (i, j, k, 1).
std::array<double, 3> Grid::world(double i, double j, double k) const {
  std::array<double, 3> w{};
  for (int r = 0; r < 3; ++r)
    w[r] = affine[4 * r] * i + affine[4 * r + 1] * j + affine[4 * r + 2] * k + affine[4 * r + 3];
  return w;
}

const char* affine_fault(const Affine& a) {
  for (double v : a)
    if (!std::isfinite(v)) return "holds NaN or inf";
  const double det = a[0] * (a[5] * a[10] - a[6] * a[9]) - a[1] * (a[4] * a[10] - a[6] * a[8]) +
                     a[2] * (a[4] * a[9] - a[5] * a[8]);
  double columns = 1;
  for (int c = 0; c < 3; ++c)
    columns *= std::sqrt(a[c] * a[c] + a[4 + c] * a[4 + c] + a[8 + c] * a[8 + c]);
  if (!(std::fabs(det) >= 1e-9 * columns) || columns == 0) return "is singular";
  return nullptr;
}

// Reports whichever of spacing or affine differs most; spacing wins a tie because it is the
// easier difference for a user to recognise.
double grid_difference(const Grid& a, const Grid& b, std::string* what) {
  auto text3 = [](const std::array<double, 3>& v) {
    return num(v[0]) + "x" + num(v[1]) + "x" + num(v[2]);
  };
  // Different dims can never be aligned, whatever the tolerance.
  if (a.dims != b.dims) {
    if (what) {
      *what = "dims differ (" + io_detail::dims_text({a.dims.begin(), a.dims.end()}) + " vs " +
              io_detail::dims_text({b.dims.begin(), b.dims.end()}) + ")";
    }
    return std::numeric_limits<double>::infinity();
  }
  // Largest spacing difference, and the affine entry that differs most.
  double ds = 0, da = 0;
  int worst = 0;
  for (int i = 0; i < 3; ++i) ds = std::max(ds, std::fabs(a.spacing[i] - b.spacing[i]));
  for (int i = 0; i < 16; ++i) {
    double d = std::fabs(a.affine[i] - b.affine[i]);
    if (d > da) da = d, worst = i;
  }
  // NaN anywhere counts as an infinite difference.
  if (std::isnan(ds)) ds = std::numeric_limits<double>::infinity();
  if (std::isnan(da)) da = std::numeric_limits<double>::infinity();
  if (what) {
    if (ds >= da) {
      *what = "spacing differs by " + num(ds) + " mm (" + text3(a.spacing) + " vs " +
              text3(b.spacing) + ")";
    } else {
      *what = "affine differs by " + num(da) + " mm (row " + std::to_string(worst / 4) +
              ", column " + std::to_string(worst % 4) + ": " + num(a.affine[worst]) + " vs " +
              num(b.affine[worst]) + ")";
    }
  }
  return std::max(ds, da);
}

namespace {

// Effective scaling: a slope of 0 or NaN (or any non-finite value) means "no scaling".
void effective_scaling(double slope, double inter, double* s, double* i) {
  if (!std::isfinite(slope) || slope == 0) {
    *s = 1, *i = 0;
  } else {
    *s = slope, *i = std::isfinite(inter) ? inter : 0;
  }
}

template <class T>
T load(const uint8_t* bytes, int64_t i) {
  T v;
  std::memcpy(&v, bytes + i * sizeof(T), sizeof(T));
  return v;
}

// Calls f(stored value as double) for every voxel, dispatching once on the type.
template <class F>
void for_each_stored(const Volume& v, F&& f) {
  const uint8_t* p = v.bytes.data();
  const int64_t n = std::min<int64_t>(v.voxels(), v.bytes.size() / type_size(v.type));
  switch (v.type) {
    case DataType::U8:
      for (int64_t i = 0; i < n; ++i) f(i, double(p[i]));
      break;
    case DataType::I16:
      for (int64_t i = 0; i < n; ++i) f(i, double(load<int16_t>(p, i)));
      break;
    case DataType::U16:
      for (int64_t i = 0; i < n; ++i) f(i, double(load<uint16_t>(p, i)));
      break;
    case DataType::I32:
      for (int64_t i = 0; i < n; ++i) f(i, double(load<int32_t>(p, i)));
      break;
    case DataType::F32:
      for (int64_t i = 0; i < n; ++i) f(i, double(load<float>(p, i)));
      break;
  }
}

}  // namespace

// --- Scaled access ---
// One voxel; the hot loops use to_float(), which dispatches on the type once.
float Volume::value(int64_t i) const {
  double s, o, stored = 0;
  effective_scaling(scl_slope, scl_inter, &s, &o);
  const uint8_t* p = bytes.data();
  switch (type) {
    case DataType::U8:
      stored = p[i];
      break;
    case DataType::I16:
      stored = load<int16_t>(p, i);
      break;
    case DataType::U16:
      stored = load<uint16_t>(p, i);
      break;
    case DataType::I32:
      stored = load<int32_t>(p, i);
      break;
    case DataType::F32:
      stored = load<float>(p, i);
      break;
  }
  return float(stored * s + o);
}

std::vector<float> Volume::to_float() const {
  double s, o;
  effective_scaling(scl_slope, scl_inter, &s, &o);
  std::vector<float> out(voxels(), 0.0f);
  for_each_stored(*this, [&](int64_t i, double v) { out[i] = float(v * s + o); });
  return out;
}

std::vector<float> planar_floats(const std::vector<const Volume*>& volumes) {
  if (volumes.empty()) return {};
  const int64_t n = volumes[0]->voxels();
  const auto name = [](const Volume& v, size_t k) {
    return v.source.empty() ? "volume " + std::to_string(k) : v.source;
  };
  for (size_t k = 1; k < volumes.size(); ++k)
    if (volumes[k]->voxels() != n)
      throw Error("planar layout: " + name(*volumes[k], k) + " has " +
                  std::to_string(volumes[k]->voxels()) + " voxels, " + name(*volumes[0], 0) +
                  " has " + std::to_string(n));
  std::vector<float> out(size_t(n) * volumes.size(), 0.0f);
  for (size_t k = 0; k < volumes.size(); ++k) {
    double s, o;
    effective_scaling(volumes[k]->scl_slope, volumes[k]->scl_inter, &s, &o);
    float* dst = out.data() + k * size_t(n);
    for_each_stored(*volumes[k], [&](int64_t i, double v) { dst[i] = float(v * s + o); });
  }
  return out;
}

std::vector<float> planar_floats(const std::vector<Volume>& volumes, size_t first, size_t count) {
  std::vector<const Volume*> picked;
  for (size_t k = first; k < volumes.size() && k - first < count; ++k)
    picked.push_back(&volumes[k]);
  return planar_floats(picked);
}

// Non-finite voxels are skipped; an empty or all-non-finite volume gives {0, 0}.
std::array<float, 2> Volume::range() const {
  double s, o;
  effective_scaling(scl_slope, scl_inter, &s, &o);
  float lo = std::numeric_limits<float>::infinity(), hi = -lo;
  for_each_stored(*this, [&](int64_t, double v) {
    const float x = float(v * s + o);
    if (!std::isfinite(x)) return;
    lo = std::min(lo, x);
    hi = std::max(hi, x);
  });
  if (lo > hi) return {0.0f, 0.0f};  // empty or nothing finite
  return {lo, hi};
}

int64_t Volume::non_finite() const {
  double s, o;
  effective_scaling(scl_slope, scl_inter, &s, &o);
  int64_t n = 0;
  for_each_stored(*this, [&](int64_t, double v) { n += !std::isfinite(float(v * s + o)); });
  return n;
}

// --- Construction from floats ---
Volume Volume::from_float(const Grid& grid, const std::vector<float>& values) {
  return from_float_as(grid, values, DataType::F32);
}

Volume Volume::from_float_as(const Grid& grid, const std::vector<float>& values, DataType t) {
  // One value per voxel, or the volume would be inconsistent.
  if (int64_t(values.size()) != grid.voxels()) {
    throw Error("from_float: " + std::to_string(values.size()) + " values for a grid of " +
                std::to_string(grid.voxels()) + " voxels");
  }
  Volume v;
  v.grid = grid;
  v.type = t;
  v.bytes.resize(values.size() * type_size(t));
  uint8_t* p = v.bytes.data();
  // Integer targets: round to nearest, clamp to the type's range, NaN becomes 0.
  auto put = [&](auto tag, size_t i, float x) {
    using T = decltype(tag);
    T out;
    if (std::isnan(x)) {
      out = 0;
    } else {
      double r = std::nearbyint(double(x));
      r = std::clamp(r, double(std::numeric_limits<T>::lowest()),
                     double(std::numeric_limits<T>::max()));
      out = T(r);
    }
    std::memcpy(p + i * sizeof(T), &out, sizeof(T));
  };
  // Dispatch per voxel is fine here: from_float_as runs on outputs, not in kernels.
  for (size_t i = 0; i < values.size(); ++i) {
    switch (t) {
      case DataType::U8:
        put(uint8_t(), i, values[i]);
        break;
      case DataType::I16:
        put(int16_t(), i, values[i]);
        break;
      case DataType::U16:
        put(uint16_t(), i, values[i]);
        break;
      case DataType::I32:
        put(int32_t(), i, values[i]);
        break;
      case DataType::F32:
        std::memcpy(p + 4 * i, &values[i], 4);
        break;
    }
  }
  return v;
}

const std::vector<float>& zero_non_finite(const std::vector<float>& values,
                                          std::vector<float>& scratch, const std::string& what) {
  const size_t bad = static_cast<size_t>(
      std::count_if(values.begin(), values.end(), [](float v) { return !std::isfinite(v); }));
  if (bad == 0) return values;
  scratch = values;
  for (float& v : scratch)
    if (!std::isfinite(v)) v = 0.0f;
  warn(what + ": " + std::to_string(bad) + " non-finite voxel value(s) (NaN or inf) set to 0");
  return scratch;
}

}  // namespace voxfuse
