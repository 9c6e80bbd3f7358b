// Fuzzes the raw-volume layouts: the "--raw" spec text (parse_raw_spec) and the JSON sidecar
// (read_raw_sidecar). The first input byte picks which; both must throw voxfuse::Error or
// return a spec with positive dims, never crash or throw anything else.
#include <cstdint>
#include <string>

#include "fuzz_util.hpp"
#include "voxfuse/errors.hpp"
#include "voxfuse/io.hpp"

namespace {

void check(const voxfuse::RawSpec& s) {
  for (auto d : s.dims)
    if (d < 1) __builtin_trap();
  for (double sp : s.spacing)
    if (!(sp > 0)) __builtin_trap();
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  if (size == 0) return 0;
  const bool sidecar = data[0] & 1;
  const std::string text(reinterpret_cast<const char*>(data + 1), size - 1);
  try {
    if (sidecar) {
      const std::string path = voxfuse::fuzz::scratch_dir() + "/input.json";
      voxfuse::fuzz::write_file(path, data + 1, size - 1);
      check(voxfuse::read_raw_sidecar(path));
    } else {
      check(voxfuse::parse_raw_spec(text));
    }
  } catch (const voxfuse::Error&) {
  }
  return 0;
}
