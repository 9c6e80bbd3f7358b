// Headerless raw volumes (.raw, .rawb, optionally .gz): the layout comes from a "--raw" spec
// string or a JSON sidecar. The file must hold exactly header_bytes + the voxels: a shorter
// or a longer file is an Error (a longer one usually means wrong dims or type).
#include <zlib.h>

#include <algorithm>
#include <cerrno>
#include <cmath>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <memory>
#include <nlohmann/json.hpp>

#include "io_util.hpp"
#include "voxfuse/errors.hpp"
#include "voxfuse/io.hpp"
#include "voxfuse/memory.hpp"

namespace voxfuse {

namespace fs = std::filesystem;
using io_detail::ends_with;

namespace {

// Splits on sep, keeping empty fields (so "4x4x" fails as a bad dimension).
std::vector<std::string> split(const std::string& s, char sep) {
  std::vector<std::string> parts;
  size_t start = 0;
  for (size_t i = 0; i <= s.size(); ++i) {
    if (i == s.size() || s[i] == sep) parts.push_back(s.substr(start, i - start)), start = i + 1;
  }
  return parts;
}

// Whole-string number parsing; false on any leftover text.
bool parse_int(const std::string& s, int64_t* out) {
  if (s.empty()) return false;
  char* end = nullptr;
  errno = 0;
  long long v = std::strtoll(s.c_str(), &end, 10);
  if (errno || *end) return false;
  *out = v;
  return true;
}

bool parse_double(const std::string& s, double* out) {
  if (s.empty()) return false;
  char* end = nullptr;
  double v = std::strtod(s.c_str(), &end);
  if (*end || !std::isfinite(v)) return false;
  *out = v;
  return true;
}

// "91x109x91 of u8", for size messages.
std::string layout_text(const RawSpec& s) {
  return io_detail::dims_text({s.dims.begin(), s.dims.end()}) + " of " + type_name(s.type);
}

}  // namespace

// --- Specs and sidecars ---
RawSpec parse_raw_spec(const std::string& text) {
  const std::string where = "raw spec \"" + text + "\": ";
  const std::string usage =
      " (expected DIMS:TYPE[:SPACING][:be|le][:skip=BYTES], "
      "e.g. 91x109x91:u8:2x2x2:be)";
  auto parts = split(text, ':');
  if (parts.size() < 2) throw Error(where + "needs at least dims and type" + usage);
  RawSpec spec;
  // Dims: exactly three positive integers.
  auto d = split(parts[0], 'x');
  if (d.size() != 3) throw Error(where + "dims \"" + parts[0] + "\" must be NXxNYxNZ" + usage);
  for (int i = 0; i < 3; ++i) {
    if (!parse_int(d[i], &spec.dims[i]) || spec.dims[i] < 1)
      throw Error(where + "bad dimension \"" + d[i] + "\"" + usage);
  }
  try {
    spec.type = parse_type(parts[1]);
  } catch (const Error&) {
    throw Error(where + "unknown type \"" + parts[1] + "\" (u8, i16, u16, i32, f32)");
  }
  // Optional fields in any order: byte order, skip=N, spacing (one value or three).
  for (size_t i = 2; i < parts.size(); ++i) {
    const std::string& p = parts[i];
    if (p == "be" || p == "big") {
      spec.big_endian = true;
    } else if (p == "le" || p == "little") {
      spec.big_endian = false;
    } else if (p.rfind("skip=", 0) == 0) {
      int64_t n = 0;
      if (!parse_int(p.substr(5), &n) || n < 0) throw Error(where + "bad \"" + p + "\"" + usage);
      spec.header_bytes = uint64_t(n);
    } else {
      auto s = split(p, 'x');
      double v[3];
      bool ok = s.size() == 1 || s.size() == 3;
      for (size_t k = 0; ok && k < s.size(); ++k) ok = parse_double(s[k], &v[k]) && v[k] > 0;
      if (!ok) throw Error(where + "bad spacing \"" + p + "\"" + usage);
      for (int k = 0; k < 3; ++k) spec.spacing[k] = s.size() == 1 ? v[0] : v[k];
    }
  }
  return spec;
}

// A sidecar's errors name the sidecar, not the raw file.
RawSpec read_raw_sidecar(const std::string& json_path) {
  std::ifstream in(json_path);
  if (!in) throw Error(json_path + ": cannot open the sidecar");
  nlohmann::json j;
  try {
    in >> j;
  } catch (const nlohmann::json::exception& e) {
    throw Error(json_path + ": invalid JSON: " + e.what());
  }
  RawSpec spec;
  // Every field is checked for type, so a typo gives a message rather than an exception.
  try {
    if (!j.is_object() || !j.contains("dims") || !j.contains("type"))
      throw Error("needs at least \"dims\" and \"type\"");
    const auto& dims = j.at("dims");
    if (!dims.is_array() || dims.size() != 3) throw Error("\"dims\" must be an array of 3");
    for (int i = 0; i < 3; ++i) {
      if (!dims[i].is_number_integer() || dims[i].get<int64_t>() < 1)
        throw Error("\"dims\" must hold positive integers");
      spec.dims[i] = dims[i].get<int64_t>();
    }
    if (!j["type"].is_string()) throw Error("\"type\" must be a string");
    spec.type = parse_type(j["type"].get<std::string>());
    if (j.contains("spacing")) {
      const auto& sp = j["spacing"];
      if (!sp.is_array() || sp.size() != 3) throw Error("\"spacing\" must be an array of 3");
      for (int i = 0; i < 3; ++i) {
        if (!sp[i].is_number() || !(sp[i].get<double>() > 0))
          throw Error("\"spacing\" must hold positive numbers");
        spec.spacing[i] = sp[i].get<double>();
      }
    }
    if (j.contains("endian")) {
      const std::string e = j["endian"].is_string() ? j["endian"].get<std::string>() : "";
      if (e != "big" && e != "little" && e != "be" && e != "le")
        throw Error("\"endian\" must be \"big\" or \"little\"");
      spec.big_endian = e == "big" || e == "be";
    }
    if (j.contains("header_bytes")) {
      if (!j["header_bytes"].is_number_unsigned()) throw Error("\"header_bytes\" must be >= 0");
      spec.header_bytes = j["header_bytes"].get<uint64_t>();
    }
  } catch (const Error& e) {
    throw Error(json_path + ": " + e.what());
  }
  return spec;
}

// t1.rawb.gz.json first, then t1.json.
std::optional<std::string> find_raw_sidecar(const std::string& raw_path) {
  std::error_code ec;
  if (fs::is_regular_file(raw_path + ".json", ec)) return raw_path + ".json";
  std::string base = raw_path;
  for (const char* ext : {".gz", ".rawb", ".raw"}) {
    if (ends_with(base, ext)) base.resize(base.size() - std::strlen(ext));
  }
  if (base != raw_path && fs::is_regular_file(base + ".json", ec)) return base + ".json";
  return std::nullopt;
}

// --- Reading ---
// Sizes are checked up front for plain files and while decompressing for .gz ones.
Volume read_raw(const std::string& path, const RawSpec& spec) {
  std::error_code ec;
  if (!fs::is_regular_file(path, ec)) throw Error(path + ": no such file");
  const int64_t nvox =
      io_detail::checked_voxels(path, "raw layout", {spec.dims.begin(), spec.dims.end()});
  const uint64_t data_bytes = uint64_t(nvox) * type_size(spec.type);
  const uint64_t want = spec.header_bytes + data_bytes;
  const std::string need = "layout " + layout_text(spec) + " needs " + std::to_string(data_bytes) +
                           (spec.header_bytes ? " + " + std::to_string(spec.header_bytes) : "");
  const bool gz = ends_with(path, ".gz");

  // Uncompressed: the size is known before reading anything.
  if (!gz) {
    const uint64_t size = fs::file_size(path, ec);
    if (ec) throw Error(path + ": cannot read: " + ec.message());
    if (size != want) throw Error(path + ": file is " + std::to_string(size) + " bytes, " + need);
  }

  // zlib reads both forms (uncompressed transparently); memory grows with the data actually
  // decompressed, so a tiny .gz with huge stated dims fails without a huge allocation.
  gzFile f = gzopen(path.c_str(), "rb");
  if (!f) throw Error(path + ": cannot open: " + std::strerror(errno));
  std::unique_ptr<gzFile_s, decltype(&gzclose)> guard(f, &gzclose);
  gzbuffer(f, 1 << 20);
  require_memory(path, want);
  std::vector<uint8_t> bytes;
  bytes.reserve(size_t(std::min<uint64_t>(want, uint64_t(64) << 20)));
  uint64_t got = 0;
  while (got < want) {
    const uint64_t chunk = std::min<uint64_t>(want - got, uint64_t(16) << 20);
    bytes.resize(size_t(got + chunk));
    const int r = gzread(f, bytes.data() + got, unsigned(chunk));
    if (r < 0) {
      int code = 0;
      throw Error(path + ": corrupt compressed data: " + gzerror(f, &code));
    }
    got += uint64_t(r);
    if (r == 0) break;
  }
  if (got < want) {
    throw Error(path + ": " + (gz ? "decompressed data is " : "file is ") + std::to_string(got) +
                " bytes, " + need);
  }
  if (gz) {
    // Anything left after the voxels means the layout is probably wrong.
    uint64_t extra = 0;
    char buf[65536];
    int r;
    while ((r = gzread(f, buf, sizeof buf)) > 0) extra += uint64_t(r);
    if (extra > 0) {
      throw Error(path + ": decompressed data is " + std::to_string(got + extra) + " bytes, " +
                  need + " (check the dims and type)");
    }
  }

  // Raw files carry no orientation: the grid is the spacing diagonal.
  Volume v;
  v.source = path;
  v.type = spec.type;
  v.grid.dims = spec.dims;
  v.grid.spacing = spec.spacing;
  v.grid.affine = affine_from_spacing(spec.spacing);
  if (spec.header_bytes == 0) {
    v.bytes = std::move(bytes);
  } else {
    v.bytes.assign(bytes.begin() + int64_t(spec.header_bytes), bytes.end());
  }
  if (spec.big_endian != io_detail::host_is_big_endian())
    io_detail::swap_bytes(v.bytes.data(), size_t(nvox), type_size(spec.type));
  return v;
}

}  // namespace voxfuse
