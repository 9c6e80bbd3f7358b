// NIfTI-1/2 reading and NIfTI-1 writing through nifti_clib.
//
// Reading validates the raw header (dims, vox_offset, file size) before any voxel memory is
// allocated, then lets nifti_image_read/load do the byte swapping. Datatypes outside voxfuse's
// five are converted: int8 -> i16, float64 -> f32, uint32/int64/uint64 -> i32 when every
// value fits (else an Error); complex, RGB and float128 are rejected.
//
// Writing builds the header with nifti_clib (nifti_convert_nim2n1hdr) but writes the bytes
// with zlib itself: nifti_image_write() ignores data write errors, which would let a full
// disk pass silently. Compression follows the .gz extension, as nifti_clib would.
#include <nifti2_io.h>
#include <zlib.h>

#include <algorithm>
#include <cerrno>
#include <cmath>
#include <cstring>
#include <filesystem>
#include <limits>
#include <memory>
#include <mutex>

#include "io_util.hpp"
#include "voxfuse/errors.hpp"
#include "voxfuse/io.hpp"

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
    h.single_file = std::strncmp(n2->magic, "n+2", 3) == 0;
  } else {
    auto* n1 = static_cast<nifti_1_header*>(raw.get());
    if (n1->sizeof_hdr != 348) swap_nifti_header(n1, 1);
    h.sizeof_hdr = n1->sizeof_hdr;
    dim0 = n1->dim[0];
    dim0_value = dim0;
    if (dim0 >= 1 && dim0 <= 7) h.dims.assign(n1->dim + 1, n1->dim + 1 + dim0);
    h.datatype = n1->datatype;
    h.vox_offset_value = n1->vox_offset;
    h.single_file = std::strncmp(n1->magic, "n+1", 3) == 0;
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

// Converts nifti_clib's loaded data (host byte order) to one of voxfuse's types.
void convert_data(const std::string& path, const nifti_image* nim, Volume* v) {
  const int64_t n = nim->nvox;
  const auto* src = static_cast<const uint8_t*>(nim->data);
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
      throw Error(path + ": " + type_text(nim->datatype) + " values " + std::to_string(lo) +
                  " to " + std::to_string(hi) + " do not fit in i32");
    widen(tag, DataType::I32, int32_t());
  };
  auto copy = [&](DataType to) {
    v->type = to;
    v->bytes.assign(src, src + n * type_size(to));
  };
  switch (nim->datatype) {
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
      widen(double(), DataType::F32, float());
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

// sform if its code is set, else qform if set, else the spacing diagonal (NIfTI's rule).
Affine choose_affine(const nifti_image* nim, const std::array<double, 3>& spacing) {
  const nifti_dmat44* m = nim->sform_code > 0   ? &nim->sto_xyz
                          : nim->qform_code > 0 ? &nim->qto_xyz
                                                : nullptr;
  if (!m) return affine_from_spacing(spacing);
  Affine a{};
  for (int r = 0; r < 4; ++r)
    for (int c = 0; c < 4; ++c) a[4 * r + c] = m->m[r][c];
  return a;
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
    throw Error(path + ": 4D file with " + std::to_string(frames) + " volumes (dims " +
                dims_text(h.dims) + "); only 3D volumes can be read");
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

  // 2. nifti_clib's view of the header (affines, scaling, the image file name).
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
  const std::string iname = nim->iname ? nim->iname : path;
  check_room(iname, gz || ends_with(iname, ".gz"), nim->iname_offset, data_bytes,
             "header says dims " + dims_text(h.dims) + " of " + type_text(nim->datatype));

  // 4. The voxels; a short read (truncated or corrupt .gz) fails here.
  if (nifti_image_load(nim.get()) != 0 || !nim->data)
    throw Error(path + ": could not read the voxel data (file truncated or corrupt; " + need + ")");

  // 5. The volume: dims (missing trailing ones are 1), spacing from pixdim, affine, data.
  Volume v;
  v.source = path;
  v.grid.dims = {h.dims[0], h.dims.size() > 1 ? h.dims[1] : 1, h.dims.size() > 2 ? h.dims[2] : 1};
  const double d[3] = {nim->dx, nim->dy, nim->dz};
  for (int i = 0; i < 3; ++i) {
    double s = std::fabs(d[i]);
    v.grid.spacing[i] = (std::isfinite(s) && s > 0) ? s : 1.0;
  }
  v.grid.affine = choose_affine(nim.get(), v.grid.spacing);
  // Store the effective scaling: slope 0 or NaN means none.
  const bool scaled = std::isfinite(nim->scl_slope) && nim->scl_slope != 0;
  v.scl_slope = scaled ? nim->scl_slope : 1.0;
  v.scl_inter = scaled && std::isfinite(nim->scl_inter) ? nim->scl_inter : 0.0;
  convert_data(path, nim.get(), &v);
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

  // Grid: pixdim = spacing, sform = the affine, qform = its closest rigid+scale form.
  for (int i = 0; i < 3; ++i) nim->pixdim[i + 1] = g.spacing[i];
  nim->dx = g.spacing[0], nim->dy = g.spacing[1], nim->dz = g.spacing[2];
  nim->pixdim[4] = nim->dt = 1.0;
  for (int r = 0; r < 4; ++r)
    for (int c = 0; c < 4; ++c) nim->sto_xyz.m[r][c] = g.affine[4 * r + c];
  nim->sto_ijk = nifti_dmat44_inverse(nim->sto_xyz);
  nim->sform_code = NIFTI_XFORM_SCANNER_ANAT;
  double qdx, qdy, qdz;
  nifti_dmat44_to_quatern(nim->sto_xyz, &nim->quatern_b, &nim->quatern_c, &nim->quatern_d,
                          &nim->qoffset_x, &nim->qoffset_y, &nim->qoffset_z, &qdx, &qdy, &qdz,
                          &nim->qfac);
  nim->qform_code = NIFTI_XFORM_SCANNER_ANAT;
  nim->qto_xyz = nifti_quatern_to_dmat44(nim->quatern_b, nim->quatern_c, nim->quatern_d,
                                         nim->qoffset_x, nim->qoffset_y, nim->qoffset_z,
                                         g.spacing[0], g.spacing[1], g.spacing[2], nim->qfac);
  nim->qto_ijk = nifti_dmat44_inverse(nim->qto_xyz);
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

// Writes header, an empty extension block and the frames' bytes; every call is checked.
void write_file(const std::string& path, const std::string& tmp, const nifti_1_header& hdr,
                const std::vector<const Volume*>& frames) {
  // zlib's "T" mode writes plain bytes, so one code path serves .nii and .nii.gz.
  const bool gz = ends_with(path, ".gz");
  gzFile f = gzopen(tmp.c_str(), gz ? "wb6" : "wbT");
  if (!f) throw Error(path + ": cannot create " + tmp + ": " + std::strerror(errno));
  gzbuffer(f, 1 << 20);
  auto put = [&](const void* data, size_t n) {
    const auto* p = static_cast<const uint8_t*>(data);
    while (n > 0) {
      const unsigned chunk = unsigned(std::min<size_t>(n, size_t(1) << 30));
      if (gzwrite(f, p, chunk) != int(chunk)) {
        int code = 0;
        std::string msg = gzerror(f, &code);
        if (code == Z_ERRNO) msg = std::strerror(errno);
        gzclose(f);
        throw Error(path + ": write failed: " + msg);
      }
      p += chunk, n -= chunk;
    }
  };
  const char extension[4] = {0, 0, 0, 0};
  put(&hdr, sizeof hdr);
  put(extension, sizeof extension);
  for (const Volume* v : frames) put(v->bytes.data(), v->bytes.size());
  if (gzclose(f) != Z_OK) throw Error(path + ": write failed when closing the file");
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
