// Small helpers shared by the io sources (not public API): suffix tests, number and dims
// formatting for messages, voxel-count checks and byte swapping.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

namespace voxfuse::io_detail {

/// Largest voxel count any reader accepts (2^34): beyond it a header is taken as corrupt.
constexpr int64_t kMaxVoxels = int64_t(1) << 34;

/// Case-insensitive suffix test.
bool ends_with(const std::string& text, const std::string& suffix);

/// A number in the shortest readable form ("2", "0.5", "1e+20").
std::string num(double v);

/// "91x109x91".
std::string dims_text(const std::vector<int64_t>& dims);

/// The product of dims; throws Error "PATH: CONTEXT dims AxBxC ..." when a dim is < 1, the
/// product overflows int64, or it exceeds kMaxVoxels.
int64_t checked_voxels(const std::string& path, const std::string& context,
                       const std::vector<int64_t>& dims);

bool host_is_big_endian();

/// Reverses the byte order of count elements of elem_size bytes in place.
void swap_bytes(uint8_t* data, size_t count, size_t elem_size);

/// A run of bytes to write.
struct ByteSpan {
  const uint8_t* data;
  size_t size;
};
/// Writes the parts one after another to `file` (a new file): plain when level < 0, else
/// gzip at that libdeflate level (1 fastest .. 12 smallest). Throws Error "PATH: ..." on any
/// failed write; `path` is the name messages use.
void write_bytes(const std::string& path, const std::string& file,
                 const std::vector<ByteSpan>& parts, int level);

}  // namespace voxfuse::io_detail
