// Helpers shared by the io sources: suffixes, message formatting, voxel counts, byte swaps.
#include "io_util.hpp"

#include <algorithm>
#include <cctype>
#include <cstdio>
#include <utility>

#include "voxfuse/errors.hpp"

namespace voxfuse::io_detail {

// Extensions are compared without case (T1.NII.GZ is a NIfTI file).
bool ends_with(const std::string& text, const std::string& suffix) {
  if (suffix.size() > text.size()) return false;
  return std::equal(suffix.begin(), suffix.end(), text.end() - suffix.size(),
                    [](char a, char b) { return std::tolower(a) == std::tolower(b); });
}

// Six significant digits: enough for mm in messages, short enough to read.
std::string num(double v) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "%.6g", v);
  return buf;
}

std::string dims_text(const std::vector<int64_t>& dims) {
  std::string s;
  for (size_t i = 0; i < dims.size(); ++i) s += (i ? "x" : "") + std::to_string(dims[i]);
  return s;
}

// Every reader calls this before allocating, so absurd dims fail with a message.
int64_t checked_voxels(const std::string& path, const std::string& context,
                       const std::vector<int64_t>& dims) {
  const std::string what = path + ": " + context + " dims " + dims_text(dims);
  if (dims.empty()) throw Error(path + ": " + context + " no dims");
  int64_t n = 1;
  for (int64_t d : dims) {
    if (d < 1) throw Error(what + ": every dimension must be at least 1");
  }
  // Multiply with overflow detection first, so the message can say which limit failed.
  for (int64_t d : dims) {
    if (__builtin_mul_overflow(n, d, &n))
      throw Error(what + ": their product overflows int64 (corrupt header?)");
  }
  if (n > kMaxVoxels)
    throw Error(what + " = " + std::to_string(n) +
                " voxels, more than the 2^34 limit (corrupt header?)");
  return n;
}

// --- Byte order ---
bool host_is_big_endian() {
  const uint16_t probe = 1;
  return *reinterpret_cast<const uint8_t*>(&probe) == 0;
}

void swap_bytes(uint8_t* data, size_t count, size_t elem_size) {
  if (elem_size < 2) return;
  for (size_t i = 0; i < count; ++i, data += elem_size) std::reverse(data, data + elem_size);
}

}  // namespace voxfuse::io_detail
