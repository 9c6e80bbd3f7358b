// NIfTI-1/2 reading and NIfTI-1 writing through nifti_clib.
//
// Reading validates the raw header (dims, vox_offset, file size) before any voxel memory is
// allocated and takes the header's fields from nifti_clib (nifti_image_read), but reads the
// voxels itself, from exactly the file named (nifti_clib would read X.nii for X.nii.gz when
// both exist) and unaltered (nifti_clib sets NaN and inf floats to 0, which would hide them
// from the mask and from `info`). Datatypes outside voxfuse's five are converted: int8 -> i16,
// float64 -> f32, uint32/int64/uint64 -> i32 when every value fits (else an Error), and the
// scaled values must fit in float32 too; complex, RGB and float128 are rejected.
// Geometry follows NIfTI (sform if its code is set, else qform, else pixdim) and, for ANALYZE
// 7.5 pairs, SPM's reading of the originator field (as nibabel does); voxel sizes must be
// positive and the chosen affine finite and invertible.
//
// Writing builds the header with nifti_clib (nifti_convert_nim2n1hdr) but writes the bytes
// with zlib itself: nifti_image_write() ignores data write errors, which would let a full
// disk pass silently. Compression follows the .gz extension, as nifti_clib would.
#include <nifti2_io.h>
#include <zlib.h>

#include <algorithm>
#include <array>
#include <cctype>
#include <cerrno>
#include <cmath>
#include <cstring>
#include <filesystem>
#include <limits>
#include <memory>
#include <mutex>
#include <vector>

#include "io_util.hpp"
#include "voxfuse/errors.hpp"
#include "voxfuse/io.hpp"
#include "voxfuse/memory.hpp"

namespace voxfuse {

namespace fs = std::filesystem;
using io_detail::dims_text;
using io_detail::ends_with;

namespace {

// nifti_clib prints to stderr on its own; level 0 keeps it quiet (our Errors say it all).
void quiet_nifti_lib() {
  static std::once_flag once;
  std::call_once(once, [] { nifti_set_debug_level(0); });
}

struct NimDeleter {
  void operator()(nifti_image* nim) const { nifti_image_free(nim); }
};
using NimPtr = std::unique_ptr<nifti_image, NimDeleter>;

// The fields of a raw header that must be checked before nifti_clib allocates anything.
struct RawHeader {
  int version = 1;
  int sizeof_hdr = 0;
  std::vector<int64_t> dims;  // dim[1..dim[0]]
  int datatype = 0;
  int64_t vox_offset = 0;
  double vox_offset_value = 0;  // as stored (a float in NIfTI-1), before the range check
  bool single_file = true;      // magic "n+1" / "n+2"
  bool analyze = false;         // no NIfTI magic: ANALYZE 7.5
  std::array<int16_t, 3> origin = {0, 0, 0};  // ANALYZE: SPM's originator (1-based voxel)
  std::array<double, 3> pixdim = {0, 0, 0};   // as stored: nifti_clib makes 0 into 1
};

// A datatype as messages show it: voxfuse's names where they exist, else nifti_clib's.
std::string type_text(int datatype) {
  switch (datatype) {
    case DT_UINT8:
      return "u8";
    case DT_INT16:
      return "i16";
    case DT_UINT16:
      return "u16";
    case DT_INT32:
      return "i32";
    case DT_FLOAT32:
      return "f32";
    default:
      return nifti_datatype_to_string(datatype);
  }
}

// Reads the header alone (nifti_read_header does not swap; we do) and checks its dims.
RawHeader read_raw_header(const std::string& path) {
  int nver = -1;
  std::unique_ptr<void, decltype(&free)> raw(nifti_read_header(path.c_str(), &nver, 0), &free);
  if (!raw) {
    std::error_code ec;
    const auto size = fs::file_size(path, ec);
    const std::string size_text =
        !ec && !ends_with(path, ".gz") ? "; file is " + std::to_string(size) + " bytes" : "";
    throw Error(path + ": not a NIfTI file (no valid NIfTI-1 or NIfTI-2 header" + size_text + ")");
  }
  RawHeader h;
  int dim0 = 0;
  int64_t dim0_value = 0;  // as stored, for the message
  if (nver == 2) {
    auto* n2 = static_cast<nifti_2_header*>(raw.get());
    if (n2->sizeof_hdr != 540) swap_nifti_header(n2, 2);
    h.version = 2;
    h.sizeof_hdr = n2->sizeof_hdr;
    // dim[0] is int64 here: checked before narrowing (a huge dim[0] truncated to 3 passed our
    // check while nifti_clib read that many dims and overran its stack; found by fuzzing).
    dim0 = n2->dim[0] >= 1 && n2->dim[0] <= 7 ? int(n2->dim[0]) : 0;
    dim0_value = n2->dim[0];
    if (dim0 >= 1 && dim0 <= 7) h.dims.assign(n2->dim + 1, n2->dim + 1 + dim0);
    h.datatype = n2->datatype;
    h.vox_offset_value = double(n2->vox_offset);
    for (int i = 0; i < 3; ++i) h.pixdim[i] = double(n2->pixdim[i + 1]);
    h.single_file = std::strncmp(n2->magic, "n+2", 3) == 0;
  } else {
    auto* n1 = static_cast<nifti_1_header*>(raw.get());
    uint8_t file_bytes[sizeof(nifti_1_header)];  // in file order, before any swap
    std::memcpy(file_bytes, n1, sizeof file_bytes);
    const bool swapped = n1->sizeof_hdr != 348;
    if (swapped) swap_nifti_header(n1, 1);
    h.sizeof_hdr = n1->sizeof_hdr;
    dim0 = n1->dim[0];
    dim0_value = dim0;
    if (dim0 >= 1 && dim0 <= 7) h.dims.assign(n1->dim + 1, n1->dim + 1 + dim0);
    h.datatype = n1->datatype;
    h.vox_offset_value = n1->vox_offset;
    for (int i = 0; i < 3; ++i) h.pixdim[i] = double(n1->pixdim[i + 1]);
    h.single_file = std::strncmp(n1->magic, "n+1", 3) == 0;
    h.analyze = !h.single_file && std::strncmp(n1->magic, "ni1", 3) != 0;
    if (h.analyze) {
      // SPM keeps the origin in five int16 at byte 253 (the data_history's originator),
      // where NIfTI has the xform codes and quatern_b: read from the unswapped bytes.
      for (int a = 0; a < 3; ++a) {
        uint8_t b[2] = {file_bytes[253 + 2 * a], file_bytes[254 + 2 * a]};
        if (swapped) std::swap(b[0], b[1]);
        std::memcpy(&h.origin[a], b, 2);
      }
    }
  }
  // nifti_read_header also accepts junk as ANALYZE; a real header states its own size.
  const int expect_size = h.version == 2 ? 540 : 348;
  if (h.sizeof_hdr != expect_size) {
    throw Error(path + ": not a NIfTI file (header size field is " + std::to_string(h.sizeof_hdr) +
                ", expected " + std::to_string(expect_size) + ")");
  }
  if (dim0 < 1 || dim0 > 7)
    throw Error(path + ": header dim[0] is " + std::to_string(dim0_value) +
                ", expected 1 to 7 (corrupt?)");
  // An offset beyond 2^48 bytes (or NaN) cannot hold voxels in any file; converting a float
  // beyond int64 is undefined behaviour, and nifti_clib would do it unchecked, as it would
  // add offset + data size: refuse it here.
  const double off = h.vox_offset_value;
  if (!(off >= -1e9 && off <= 0x1p48))
    throw Error(path + ": vox_offset " + std::to_string(off) +
                " is not a usable byte offset (corrupt header?)");
  h.vox_offset = int64_t(off);
  return h;
}

// Bytes per voxel of a readable datatype (nifti_clib's table).
int64_t bytes_per_voxel(int datatype) {
  int nbyper = 0, swapsize = 0;
  nifti_datatype_sizes(datatype, &nbyper, &swapsize);
  return nbyper;
}

// The image file `file` must hold `offset` + `data` bytes: exactly when uncompressed; when
// compressed, within deflate's at most 1032-fold expansion (nifti_image_load allocates all the
// voxels before it decompresses them, so a corrupt header on a small .gz is refused here).
void check_room(const std::string& file, bool compressed, int64_t offset, int64_t data,
                const std::string& what) {
  std::error_code ec;
  const auto size = fs::file_size(file, ec);
  if (ec) throw Error(file + ": cannot read the image file: " + ec.message());
  const std::string need = what + " need " + std::to_string(data) + " + " + std::to_string(offset);
  if (!compressed) {
    if (int64_t(size) < offset + data)
      throw Error(file + ": file is " + std::to_string(size) + " bytes, " + need);
    return;
  }
  const double most = 1032.0 * double(size) + 65536.0;
  if (double(offset) + double(data) > most)
    throw Error(file + ": compressed file of " + std::to_string(size) +
                " bytes cannot hold the data: " + need + " (at most " +
                std::to_string(int64_t(most)) + " once decompressed)");
}

// Converts voxels in host byte order (`src`, nvox of `datatype`) to one of voxfuse's types.
void convert_data(const std::string& path, int datatype, const uint8_t* src, int64_t n, Volume* v) {
  auto widen = [&](auto tag, DataType to, auto out_tag) {
    using S = decltype(tag);
    using D = decltype(out_tag);
    v->type = to;
    v->bytes.resize(n * sizeof(D));
    for (int64_t i = 0; i < n; ++i) {
      S s;
      std::memcpy(&s, src + i * sizeof(S), sizeof(S));
      D d = D(s);
      std::memcpy(v->bytes.data() + i * sizeof(D), &d, sizeof(D));
    }
  };
  // 64-bit and unsigned 32-bit integers become i32 only when no value is lost.
  auto to_i32 = [&](auto tag) {
    using S = decltype(tag);
    S lo = std::numeric_limits<S>::max(), hi = std::numeric_limits<S>::lowest();
    for (int64_t i = 0; i < n; ++i) {
      S s;
      std::memcpy(&s, src + i * sizeof(S), sizeof(S));
      lo = std::min(lo, s), hi = std::max(hi, s);
    }
    if (n > 0 && (double(lo) < double(INT32_MIN) || double(hi) > double(INT32_MAX)))
      throw Error(path + ": " + type_text(datatype) + " values " + std::to_string(lo) + " to " +
                  std::to_string(hi) + " do not fit in i32");
    widen(tag, DataType::I32, int32_t());
  };
  // float64 becomes f32; NaN and inf stay what they are, finite values beyond float's range
  // would become inf and are refused.
  auto to_f32 = [&] {
    double worst = 0;
    for (int64_t i = 0; i < n; ++i) {
      double d;
      std::memcpy(&d, src + i * sizeof d, sizeof d);
      if (std::isfinite(d)) worst = std::max(worst, std::fabs(d));
    }
    if (worst > double(std::numeric_limits<float>::max()))
      throw Error(path + ": float64 values up to " + io_detail::num(worst) +
                  " lie beyond the float32 range (+-3.40282e+38)");
    widen(double(), DataType::F32, float());
  };
  auto copy = [&](DataType to) {
    v->type = to;
    v->bytes.assign(src, src + n * type_size(to));
  };
  switch (datatype) {
    case DT_UINT8:
      copy(DataType::U8);
      break;
    case DT_INT16:
      copy(DataType::I16);
      break;
    case DT_UINT16:
      copy(DataType::U16);
      break;
    case DT_INT32:
      copy(DataType::I32);
      break;
    case DT_FLOAT32:
      copy(DataType::F32);
      break;
    case DT_INT8:
      widen(int8_t(), DataType::I16, int16_t());
      break;
    case DT_FLOAT64:
      to_f32();
      break;
    case DT_UINT32:
      to_i32(uint32_t());
      break;
    case DT_INT64:
      to_i32(int64_t());
      break;
    case DT_UINT64:
      to_i32(uint64_t());
      break;
  }
  if (type_text(datatype) != type_name(v->type)) {
    v->stored_type = nifti_datatype_to_string(datatype);  // "NIFTI_TYPE_INT8"
    if (v->stored_type.rfind("NIFTI_TYPE_", 0) == 0) v->stored_type.erase(0, 11);
    for (char& c : v->stored_type) c = char(std::tolower(static_cast<unsigned char>(c)));
  }
}

// The datatypes convert_data() handles; the check runs before the voxels are read.
bool datatype_readable(int dt) {
  switch (dt) {
    case DT_UINT8:
    case DT_INT16:
    case DT_UINT16:
    case DT_INT32:
    case DT_FLOAT32:
    case DT_INT8:
    case DT_FLOAT64:
    case DT_UINT32:
    case DT_INT64:
    case DT_UINT64:
      return true;
    default:
      return false;
  }
}

// The pair's image file beside header `path` (X.hdr or X.hdr.gz): X.img or X.img.gz, the one
// compressed like the header first (when both exist the header names neither).
std::string pair_image_file(const std::string& path) {
  const bool gz = ends_with(path, ".gz");
  const std::string base = path.substr(0, path.size() - (gz ? 7 : 4));  // drop .hdr[.gz]
  const std::string ext = path.substr(base.size(), 3 + 1);              // ".hdr" as spelt
  const std::string img = base + (ext == ".HDR" ? ".IMG" : ".img");
  std::error_code ec;
  for (const std::string& c :
       gz ? std::vector<std::string>{img + ".gz", img} : std::vector<std::string>{img, img + ".gz"})
    if (fs::is_regular_file(c, ec)) return c;
  throw Error(path + ": the image file " + img + " of this header pair does not exist");
}

// Reads `bytes` voxel bytes at `offset` of `file` (plain or gzip: zlib reads both) into out.
void read_voxel_bytes(const std::string& file, int64_t offset, int64_t bytes,
                      const std::string& need, std::vector<uint8_t>* out) {
  gzFile f = gzopen(file.c_str(), "rb");
  if (!f) throw Error(file + ": cannot open: " + std::strerror(errno));
  gzbuffer(f, 1 << 20);
  out->resize(size_t(bytes));
  bool ok = offset == 0 || gzseek(f, z_off_t(offset), SEEK_SET) == z_off_t(offset);
  for (int64_t done = 0; ok && done < bytes;) {
    const unsigned chunk = unsigned(std::min<int64_t>(bytes - done, int64_t(1) << 30));
    const int got = gzread(f, out->data() + done, chunk);
    ok = got == int(chunk);
    done += std::max(got, 0);
  }
  gzclose(f);
  if (!ok)
    throw Error(file + ": could not read the voxel data (file truncated or corrupt; " + need + ")");
}

Affine to_affine(const nifti_dmat44& m) {
  Affine a{};
  for (int r = 0; r < 4; ++r)
    for (int c = 0; c < 4; ++c) a[4 * r + c] = m.m[r][c];
  return a;
}

// The voxel sizes pixdim[1..3] as stored (their magnitudes), or why they are unusable.
bool pixdim_spacing(const RawHeader& h, std::array<double, 3>* out, std::string* why) {
  const auto& d = h.pixdim;
  for (int i = 0; i < 3; ++i) {
    if (!std::isfinite(d[i]) || d[i] == 0) {
      *why = "pixdim[" + std::to_string(i + 1) + "] is " + io_detail::num(d[i]);
      return false;
    }
    (*out)[i] = std::fabs(d[i]);
  }
  return true;
}

// Grid geometry by NIfTI's rule (sform if its code is set, else qform, else pixdim) or, for
// ANALYZE 7.5, nibabel's and SPM's: x flipped (radiological), the origin from the
// originator when it lies near the volume, else the centre. Spacing is pixdim's, or the
// sform's column lengths when pixdim holds no usable size; NaN, inf or singular affines and
// missing voxel sizes are refused.
void set_geometry(const std::string& path, const RawHeader& h, const nifti_image* nim, Grid* g) {
  std::string why;
  const bool pixdim_ok = pixdim_spacing(h, &g->spacing, &why);
  const char* source = "the sform";
  if (h.analyze) {
    if (!pixdim_ok) throw Error(path + ": " + why + ": voxel sizes must be non-zero numbers");
    g->sform_code = g->qform_code = 0;
    Affine a = affine_from_spacing(g->spacing);
    a[0] = -a[0];
    const bool near = (h.origin[0] || h.origin[1] || h.origin[2]) && [&] {
      for (int i = 0; i < 3; ++i)
        if (!(h.origin[i] > -g->dims[i] && h.origin[i] < 2 * g->dims[i])) return false;
      return true;
    }();
    for (int i = 0; i < 3; ++i) {
      const double o = near ? h.origin[i] - 1.0 : (g->dims[i] - 1) / 2.0;
      a[4 * i + 3] = -o * a[5 * i];
    }
    g->affine = a;
    source = "the ANALYZE origin";
  } else if (nim->sform_code > 0) {
    g->affine = to_affine(nim->sto_xyz);
    if (!pixdim_ok)
      for (int c = 0; c < 3; ++c)
        g->spacing[c] = std::sqrt(std::pow(g->affine[c], 2) + std::pow(g->affine[4 + c], 2) +
                                  std::pow(g->affine[8 + c], 2));
  } else {
    if (!pixdim_ok)
      throw Error(path + ": " + why + ": voxel sizes must be non-zero numbers (and there is no " +
                  "sform to take them from)");
    if (nim->qform_code > 0) {
      // nifti_clib's qto_xyz, but with pixdim's magnitudes as the sizes, which it would
      // replace by 1 where negative.
      g->affine = to_affine(nifti_quatern_to_dmat44(
          nim->quatern_b, nim->quatern_c, nim->quatern_d, nim->qoffset_x, nim->qoffset_y,
          nim->qoffset_z, g->spacing[0], g->spacing[1], g->spacing[2], nim->qfac));
      source = "the qform";
    } else {
      g->affine = affine_from_spacing(g->spacing);
      source = "pixdim";
    }
  }
  if (!h.analyze) g->sform_code = nim->sform_code, g->qform_code = nim->qform_code;
  for (double sp : g->spacing)
    if (!(sp > 0) || !std::isfinite(sp))
      throw Error(path + ": the sform has a zero or non-finite column: no voxel size");
  if (const char* fault = affine_fault(g->affine))
    throw Error(path + ": the voxel-to-world transform from " + std::string(source) + " " + fault +
                " (sform_code " + std::to_string(nim->sform_code) + ", qform_code " +
                std::to_string(nim->qform_code) + ")");
}

}  // namespace

// --- Reading ---
Volume read_nifti(const std::string& path) {
  quiet_nifti_lib();
  std::error_code ec;
  if (!fs::exists(path, ec)) throw Error(path + ": no such file");
  if (fs::is_directory(path, ec)) throw Error(path + ": is a folder, not a NIfTI file");
  const bool gz = ends_with(path, ".gz");

  // 1. The raw header: dims, 3D-ness, datatype and offset, before anything is allocated.
  RawHeader h = read_raw_header(path);
  const int64_t nvox = io_detail::checked_voxels(path, "header says", h.dims);
  int64_t frames = 1;
  for (size_t i = 3; i < h.dims.size(); ++i) frames *= h.dims[i];
  if (frames > 1) {
    throw Error(path + ": " + std::to_string(h.dims.size()) + "D file with " +
                std::to_string(frames) + " volumes (dims " + dims_text(h.dims) +
                "); only 3D volumes can be read");
  }
  if (!datatype_readable(h.datatype)) {
    throw Error(path + ": NIfTI datatype " + type_text(h.datatype) + " (" +
                std::to_string(h.datatype) +
                ") is not supported (u8, i16, u16, i32, f32; "
                "int8, float64, uint32, int64, uint64 are converted)");
  }
  const int64_t hdr_size = h.version == 2 ? 540 : 348;
  if (h.single_file && h.vox_offset < hdr_size) {
    throw Error(path + ": vox_offset " + std::to_string(h.vox_offset) + " lies inside the " +
                std::to_string(hdr_size) + "-byte header (corrupt header?)");
  }

  // 1b. A single file must hold offset + data: checked before nifti_clib reads the header,
  // whose extension reader trusts any size below vox_offset and allocates it first (the
  // fuzzer found a 793-byte file with a huge vox_offset making it malloc 731 MB).
  if (h.single_file)
    check_room(path, gz, h.vox_offset, nvox * bytes_per_voxel(h.datatype),
               "header says dims " + dims_text(h.dims) + " of " + type_text(h.datatype));

  // 2. nifti_clib's view of the header (affines, scaling, byte order). It opens the header
  // by exactly this name; its choice of image file is not used (see the top of this file).
  NimPtr nim(nifti_image_read(path.c_str(), 0));
  if (!nim) throw Error(path + ": nifti_clib could not read the header (corrupt or unsupported)");
  if (nim->nvox != nvox) throw Error(path + ": nifti_clib reads a different voxel count");
  // nifti_clib turns an out-of-range vox_offset into INT_MIN: never a place to read from (the
  // file-size checks below would pass it, and the load would allocate the stated voxels).
  if (nim->iname_offset < 0)
    throw Error(path + ": vox_offset " + std::to_string(h.vox_offset) +
                " is out of range for nifti_clib (corrupt header?)");
  const int64_t data_bytes = nvox * nim->nbyper;
  const std::string need = "header says dims " + dims_text(h.dims) + " of " +
                           type_text(nim->datatype) + " need " + std::to_string(data_bytes) +
                           " + " + std::to_string(nim->iname_offset);

  // 3. The image file (the same file, or the .img of a pair) must hold offset + data.
  const std::string iname = h.single_file ? path : pair_image_file(path);
  check_room(iname, ends_with(iname, ".gz"), nim->iname_offset, data_bytes,
             "header says dims " + dims_text(h.dims) + " of " + type_text(nim->datatype));

  // 4. The grid: dims (missing trailing ones are 1), spacing, affine and xform codes.
  Volume v;
  v.source = path;
  v.grid.dims = {h.dims[0], h.dims.size() > 1 ? h.dims[1] : 1, h.dims.size() > 2 ? h.dims[2] : 1};
  set_geometry(path, h, nim.get(), &v.grid);

  // 5. The voxels, as stored (a short read of a truncated or corrupt .gz fails here), in
  // host byte order.
  require_memory(path, uint64_t(data_bytes) + uint64_t(nvox) * 4);  // as stored, then converted
  std::vector<uint8_t> raw;
  read_voxel_bytes(iname, nim->iname_offset, data_bytes, need, &raw);
  if (nim->byteorder != nifti_short_order() && nim->swapsize > 1)
    io_detail::swap_bytes(raw.data(), size_t(nvox), size_t(nim->swapsize));
  convert_data(path, nim->datatype, raw.data(), nvox, &v);

  // 6. Scaling: slope 0 or NaN means none; scaled values must stay within float's range.
  const bool scaled = std::isfinite(nim->scl_slope) && nim->scl_slope != 0;
  if (scaled) {
    const auto r = v.range();  // of the stored values: v has no scaling yet
    v.scl_slope = nim->scl_slope;
    v.scl_inter = std::isfinite(nim->scl_inter) ? nim->scl_inter : 0.0;
    const double worst = std::max(std::fabs(r[0] * v.scl_slope + v.scl_inter),
                                  std::fabs(r[1] * v.scl_slope + v.scl_inter));
    if (worst > double(std::numeric_limits<float>::max()))
      throw Error(path + ": scl_slope " + io_detail::num(v.scl_slope) + " and scl_inter " +
                  io_detail::num(v.scl_inter) + " scale stored values up to " +
                  io_detail::num(worst) + ", beyond the float32 range (+-3.40282e+38)");
  }
  return v;
}

namespace {

// --- Writing ---
int nifti_datatype(DataType t) {
  switch (t) {
    case DataType::U8:
      return DT_UINT8;
    case DataType::I16:
      return DT_INT16;
    case DataType::U16:
      return DT_UINT16;
    case DataType::I32:
      return DT_INT32;
    case DataType::F32:
      return DT_FLOAT32;
  }
  return DT_UNKNOWN;
}

// The qform is a rotation, the voxel sizes (pixdim) and a translation: it cannot hold a
// sheared sform. It is written as the rigid transform nearest the sform: the rotation of the
// polar decomposition of the sform's normalised columns (nifti_clib's
// nifti_dmat44_to_quatern), pixdim's sizes, and the translation that makes both agree at the
// grid's centre voxel, which halves the largest disagreement over the grid compared with
// agreeing at voxel 0. Without shear the two are the same transform.
void set_nearest_rigid_qform(const Grid& g, nifti_image* nim) {
  double qdx, qdy, qdz;
  nifti_dmat44_to_quatern(nim->sto_xyz, &nim->quatern_b, &nim->quatern_c, &nim->quatern_d,
                          &nim->qoffset_x, &nim->qoffset_y, &nim->qoffset_z, &qdx, &qdy, &qdz,
                          &nim->qfac);
  const nifti_dmat44 q =
      nifti_quatern_to_dmat44(nim->quatern_b, nim->quatern_c, nim->quatern_d, 0, 0, 0, g.spacing[0],
                              g.spacing[1], g.spacing[2], nim->qfac);
  const double c[3] = {(g.dims[0] - 1) / 2.0, (g.dims[1] - 1) / 2.0, (g.dims[2] - 1) / 2.0};
  const auto centre = g.world(c[0], c[1], c[2]);
  double off[3];
  for (int r = 0; r < 3; ++r)
    off[r] = centre[r] - (q.m[r][0] * c[0] + q.m[r][1] * c[1] + q.m[r][2] * c[2]);
  nim->qoffset_x = off[0], nim->qoffset_y = off[1], nim->qoffset_z = off[2];
  nim->qto_xyz =
      nifti_quatern_to_dmat44(nim->quatern_b, nim->quatern_c, nim->quatern_d, off[0], off[1],
                              off[2], g.spacing[0], g.spacing[1], g.spacing[2], nim->qfac);
  nim->qto_ijk = nifti_dmat44_inverse(nim->qto_xyz);
}

// Builds the NIfTI-1 header for frames (all on frames[0]'s grid) with nifti_clib.
nifti_1_header make_header(const std::string& path, const std::vector<const Volume*>& frames,
                           bool four_d) {
  const Volume& v0 = *frames[0];
  const auto& g = v0.grid;
  for (int64_t d : g.dims) {
    if (d < 1 || d > 32767)
      throw Error(path + ": cannot write dims " + dims_text({g.dims.begin(), g.dims.end()}) +
                  " to NIfTI-1 (each must be 1 to 32767)");
  }
  const int64_t nt = int64_t(frames.size());
  const int64_t dims[8] = {four_d ? 4 : 3, g.dims[0], g.dims[1], g.dims[2], nt, 1, 1, 1};
  NimPtr nim(nifti_make_new_nim(dims, nifti_datatype(v0.type), 0));
  if (!nim) throw Error(path + ": nifti_clib could not create a header");

  // Grid: pixdim = spacing, sform = the affine, qform = its nearest rigid form, each with the
  // grid's own xform code.
  for (int i = 0; i < 3; ++i) nim->pixdim[i + 1] = g.spacing[i];
  nim->dx = g.spacing[0], nim->dy = g.spacing[1], nim->dz = g.spacing[2];
  nim->pixdim[4] = nim->dt = 1.0;
  for (int r = 0; r < 4; ++r)
    for (int c = 0; c < 4; ++c) nim->sto_xyz.m[r][c] = g.affine[4 * r + c];
  nim->sto_ijk = nifti_dmat44_inverse(nim->sto_xyz);
  nim->sform_code = g.sform_code;
  nim->qform_code = g.qform_code;
  // A grid without codes whose affine is more than pixdim (an ANALYZE origin, a grid made in
  // memory) keeps it as a scanner-frame sform rather than losing it.
  if (g.sform_code <= 0 && g.qform_code <= 0 && g.affine != affine_from_spacing(g.spacing))
    nim->sform_code = NIFTI_XFORM_SCANNER_ANAT;
  set_nearest_rigid_qform(g, nim.get());
  nim->xyz_units = NIFTI_UNITS_MM;
  nim->time_units = NIFTI_UNITS_UNKNOWN;
  nim->scl_slope = v0.scl_slope;
  nim->scl_inter = v0.scl_inter;
  nim->nifti_type = NIFTI_FTYPE_NIFTI1_1;
  nim->iname_offset = 352;
  std::snprintf(nim->descrip, sizeof nim->descrip, "voxfuse");

  // nifti_clib encodes the struct; we pin the single-file fields it derives from names.
  nifti_1_header hdr;
  if (nifti_convert_nim2n1hdr(nim.get(), &hdr) != 0)
    throw Error(path + ": nifti_clib could not encode the NIfTI-1 header");
  hdr.vox_offset = 352;
  std::memcpy(hdr.magic, "n+1\0", 4);
  return hdr;
}

// Writes header, an empty extension block and the frames' bytes (gzip for .gz).
void write_file(const std::string& path, const std::string& tmp, const nifti_1_header& hdr,
                const std::vector<const Volume*>& frames) {
  static const uint8_t extension[4] = {0, 0, 0, 0};
  std::vector<io_detail::ByteSpan> parts = {{reinterpret_cast<const uint8_t*>(&hdr), sizeof hdr},
                                            {extension, sizeof extension}};
  for (const Volume* v : frames) parts.push_back({v->bytes.data(), v->bytes.size()});
  // libdeflate level 1: on probability maps (float mantissas) 1.8x faster than level 6 for
  // files under 1% larger; label maps grow by a third, from very little.
  io_detail::write_bytes(path, tmp, parts, ends_with(path, ".gz") ? 1 : -1);
}

// Common path of write_nifti and write_nifti_4d: validate, encode the header, write atomically.
void write_frames(const std::string& path, const std::vector<const Volume*>& frames, bool four_d) {
  quiet_nifti_lib();
  if (!ends_with(path, ".nii") && !ends_with(path, ".nii.gz"))
    throw Error(path + ": NIfTI output must end in .nii or .nii.gz");
  if (frames.empty()) throw Error(path + ": no volumes to write");
  const Volume& v0 = *frames[0];
  // A NIfTI header holds one grid, type and scaling: every frame must share them.
  for (size_t i = 0; i < frames.size(); ++i) {
    const Volume& v = *frames[i];
    const std::string which = frames.size() > 1 ? "frame " + std::to_string(i) + " " : "";
    if (v.type != v0.type || v.grid.dims != v0.grid.dims || v.grid.spacing != v0.grid.spacing ||
        v.grid.affine != v0.grid.affine)
      throw Error(path + ": " + which + "differs from frame 0 in type or grid");
    if (v.scl_slope != v0.scl_slope || v.scl_inter != v0.scl_inter)
      throw Error(path + ": " + which + "has different scl_slope/scl_inter from frame 0");
    if (int64_t(v.bytes.size()) != v.voxels() * int64_t(type_size(v.type)))
      throw Error(path + ": " + which + "holds " + std::to_string(v.bytes.size()) +
                  " bytes, its grid needs " + std::to_string(v.voxels() * type_size(v.type)));
  }
  const nifti_1_header hdr = make_header(path, frames, four_d);
  write_atomically(path, [&](const std::string& tmp) { write_file(path, tmp, hdr, frames); });
}

}  // namespace

void write_nifti(const std::string& path, const Volume& volume) {
  write_frames(path, {&volume}, false);
}

void write_nifti_4d(const std::string& path, const std::vector<Volume>& frames) {
  std::vector<const Volume*> ptrs;
  for (const Volume& v : frames) ptrs.push_back(&v);
  write_frames(path, ptrs, true);
}

}  // namespace voxfuse
