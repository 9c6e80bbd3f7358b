// Transforms of registration tools read as RAS world matrices: ITK / ANTs text and MATLAB v4
// binaries, FSL FLIRT scaled-voxel matrices, plain 4x4 world matrices.
#include "voxfuse/transform.hpp"

#include <cmath>
#include <cstdint>
#include <cstring>
#include <fstream>
#include <iterator>
#include <map>
#include <sstream>
#include <vector>

#include "voxfuse/affine.hpp"
#include "voxfuse/errors.hpp"

namespace voxfuse {

namespace {

constexpr size_t kMaxTransformBytes = 1 << 20;

std::string read_all(const std::string& file) {
  std::ifstream in(file, std::ios::binary);
  if (!in) throw Error(file + ": cannot open the transform file");
  std::string s;
  char buf[4096];
  while (in.read(buf, sizeof buf) || in.gcount() > 0) {
    s.append(buf, size_t(in.gcount()));
    if (s.size() > kMaxTransformBytes) throw Error(file + ": too large for a transform file");
  }
  if (s.empty()) throw Error(file + ": empty transform file");
  return s;
}

// diag(-1, -1, 1): LPS <-> RAS.
Affine flip_lps(const Affine& m) {
  Affine r = m;
  for (int i = 0; i < 2; ++i)
    for (int j = 0; j < 4; ++j) r[i * 4 + j] = -r[i * 4 + j];  // rows x, y
  for (int j = 0; j < 2; ++j)
    for (int i = 0; i < 4; ++i) r[i * 4 + j] = -r[i * 4 + j];  // columns x, y
  return r;
}

// ITK's MatrixOffsetTransformBase: T(x) = M (x - c) + t + c (LPS, fixed -> moving); the
// result is T^-1 in RAS.
Affine from_itk(const std::string& file, const std::vector<double>& p,
                const std::vector<double>& fixed) {
  if (p.size() != 12)
    throw Error(file + ": " + std::to_string(p.size()) +
                " parameters where a 3D affine transform has 12");
  if (!fixed.empty() && fixed.size() != 3)
    throw Error(file + ": " + std::to_string(fixed.size()) +
                " fixed parameters where a 3D affine transform has 3 (its centre)");
  for (double v : p)
    if (!std::isfinite(v)) throw Error(file + ": a parameter is not a finite number");
  const double c[3] = {fixed.empty() ? 0 : fixed[0], fixed.empty() ? 0 : fixed[1],
                       fixed.empty() ? 0 : fixed[2]};
  Affine t{};
  for (int i = 0; i < 3; ++i) {
    double off = p[9 + i] + c[i];
    for (int j = 0; j < 3; ++j) t[i * 4 + j] = p[i * 3 + j], off -= p[i * 3 + j] * c[j];
    t[i * 4 + 3] = off;
  }
  t[15] = 1;
  if (affine_fault(t)) throw Error(file + ": the transform's matrix is singular");
  return affine_inverse(flip_lps(t));
}

std::vector<double> numbers(const std::string& file, const std::string& text,
                            const std::string& what) {
  std::vector<double> v;
  std::istringstream in(text);
  std::string tok;
  while (in >> tok) {
    size_t used = 0;
    double x = 0;
    try {
      x = std::stod(tok, &used);
    } catch (const std::exception&) {
      used = 0;
    }
    if (used != tok.size()) throw Error(file + ": " + what + ": \"" + tok + "\" is not a number");
    v.push_back(x);
  }
  return v;
}

// "#Insight Transform File V1.0", "Transform: AffineTransform_double_3_3", "Parameters: ...",
// "FixedParameters: ...": exactly one transform.
Affine read_itk_text(const std::string& file, const std::string& text) {
  std::istringstream in(text);
  std::string line, type;
  std::vector<double> params, fixed;
  int transforms = 0;
  bool have_params = false;
  while (std::getline(in, line)) {
    if (!line.empty() && line.back() == '\r') line.pop_back();
    const size_t colon = line.find(':');
    if (line.empty() || line[0] == '#' || colon == std::string::npos) continue;
    const std::string key = line.substr(0, colon), value = line.substr(colon + 1);
    if (key == "Transform") {
      ++transforms;
      std::istringstream(value) >> type;
    } else if (key == "Parameters") {
      params = numbers(file, value, "Parameters"), have_params = true;
    } else if (key == "FixedParameters") {
      fixed = numbers(file, value, "FixedParameters");
    }
  }
  if (transforms != 1)
    throw Error(file + ": holds " + std::to_string(transforms) +
                " transforms (one affine transform supported)");
  if (type.rfind("AffineTransform_", 0) != 0 && type.rfind("MatrixOffsetTransformBase_", 0) != 0)
    throw Error(file + ": transform type " + type +
                " (AffineTransform or MatrixOffsetTransformBase supported)");
  if (type.size() < 4 || type.compare(type.size() - 4, 4, "_3_3") != 0)
    throw Error(file + ": transform type " + type + " is not 3D (_3_3)");
  if (!have_params) throw Error(file + ": no Parameters line");
  return from_itk(file, params, fixed);
}

// MATLAB level 4 matrices: 20-byte header (type MOPT, rows, columns, imaginary, name length),
// the name, then rows x columns values column by column.
Affine read_ants_mat(const std::string& file, const std::string& bytes) {
  std::map<std::string, std::vector<double>> vars;
  size_t at = 0;
  while (at < bytes.size()) {
    if (bytes.size() - at < 20) throw Error(file + ": truncated MATLAB v4 matrix header");
    int32_t h[5];
    std::memcpy(h, bytes.data() + at, 20);
    const int32_t type = h[0], rows = h[1], cols = h[2], imag = h[3], namelen = h[4];
    const int m = type / 1000, o = (type / 100) % 10, prec = (type / 10) % 10, t = type % 10;
    if (type < 0 || m != 0 || o != 0 || t != 0 || (prec != 0 && prec != 1) || imag != 0)
      throw Error(file + ": not a little-endian real MATLAB v4 matrix (type " +
                  std::to_string(type) + ")");
    if (rows < 0 || cols < 0 || rows > 64 || cols > 64 || namelen < 1 || namelen > 256)
      throw Error(file + ": MATLAB v4 matrix of " + std::to_string(rows) + "x" +
                  std::to_string(cols) + " with a name of " + std::to_string(namelen) +
                  " bytes: not a transform");
    at += 20;
    const size_t es = prec == 0 ? 8 : 4, n = size_t(rows) * size_t(cols);
    if (bytes.size() - at < size_t(namelen) + n * es)
      throw Error(file + ": truncated MATLAB v4 matrix");
    std::string name(bytes.data() + at, size_t(namelen));
    name = name.c_str();  // up to its NUL
    at += size_t(namelen);
    std::vector<double> v(n);
    for (size_t i = 0; i < n; ++i, at += es) {
      if (es == 8) {
        std::memcpy(&v[i], bytes.data() + at, 8);
      } else {
        float f;
        std::memcpy(&f, bytes.data() + at, 4);
        v[i] = f;
      }
    }
    vars[name] = v;
  }
  for (const char* key :
       {"AffineTransform_double_3_3", "AffineTransform_float_3_3",
        "MatrixOffsetTransformBase_double_3_3", "MatrixOffsetTransformBase_float_3_3"}) {
    auto it = vars.find(key);
    if (it == vars.end()) continue;
    auto f = vars.find("fixed");
    return from_itk(file, it->second, f == vars.end() ? std::vector<double>{} : f->second);
  }
  std::string names;
  for (const auto& [k, v] : vars) names += (names.empty() ? "" : ", ") + k;
  throw Error(file + ": no AffineTransform_double_3_3 in its MATLAB matrices (" + names + ")");
}

Affine rows4(const std::string& file, const std::vector<double>& v) {
  if (v.size() != 16)
    throw Error(file + ": " + std::to_string(v.size()) + " numbers where a 4x4 matrix has 16");
  Affine m{};
  for (int i = 0; i < 16; ++i) {
    if (!std::isfinite(v[i])) throw Error(file + ": a matrix entry is not a finite number");
    m[i] = v[i];
  }
  if (m[12] != 0 || m[13] != 0 || m[14] != 0 || m[15] != 1)
    throw Error(file + ": the last row is not 0 0 0 1");
  if (const char* fault = affine_fault(m)) throw Error(file + ": the matrix " + fault);
  return m;
}

// FSL's scaled-voxel coordinates of a grid: voxel * voxel size, x mirrored when the affine's
// determinant is positive (FLIRT's radiological convention).
Affine fsl_scaled(const Grid& g) {
  const Affine& a = g.affine;
  const double det = a[0] * (a[5] * a[10] - a[6] * a[9]) - a[1] * (a[4] * a[10] - a[6] * a[8]) +
                     a[2] * (a[4] * a[9] - a[5] * a[8]);
  Affine s = affine_from_spacing(g.spacing);
  if (det > 0) {
    s[0] = -g.spacing[0];
    s[3] = double(g.dims[0] - 1) * g.spacing[0];
  }
  return s;
}

bool ends_with(const std::string& s, const std::string& e) {
  return s.size() >= e.size() && s.compare(s.size() - e.size(), e.size(), e) == 0;
}

}  // namespace

Affine read_transform(const std::string& file, const Grid& moving, const Grid* flirt_reference) {
  const std::string bytes = read_all(file);
  if (bytes.find("Transform:") != std::string::npos || bytes.rfind("#Insight", 0) == 0) {
    if (flirt_reference) throw Error(file + ": an ITK transform takes no reference image");
    return read_itk_text(file, bytes);
  }
  // Text holds no NUL; a MATLAB v4 header's zero bytes do.
  if (bytes.find('\0') != std::string::npos) {
    if (flirt_reference) throw Error(file + ": an ANTs transform takes no reference image");
    return read_ants_mat(file, bytes);
  }
  const Affine m = rows4(file, numbers(file, bytes, "matrix"));
  if (ends_with(file, ".mat")) {
    if (!flirt_reference)
      throw Error(file + ": an FSL FLIRT matrix needs its reference image (VOLUME=FILE,REF)");
    // moving voxel -> moving scaled -> reference scaled -> reference voxel -> world; as a
    // world matrix: that product times inverse(moving affine).
    const Affine vox_to_world = affine_multiply(
        flirt_reference->affine, affine_multiply(affine_inverse(fsl_scaled(*flirt_reference)),
                                                 affine_multiply(m, fsl_scaled(moving))));
    return affine_multiply(vox_to_world, affine_inverse(moving.affine));
  }
  if (flirt_reference) throw Error(file + ": a reference image is for FSL FLIRT .mat files only");
  return m;
}

}  // namespace voxfuse
