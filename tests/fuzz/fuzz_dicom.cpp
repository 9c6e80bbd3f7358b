// Fuzzes the DICOM reader (read_volume on a .dcm file holding the input bytes): it must throw
// voxfuse::Error or return a volume whose bytes match its dims and type, never crash or hang.
// GDCM reads from files and aborts on some malformed streams (Debian builds it with
// assertions on), which host/io/dicom_check.cpp must catch first; this target checks that.
#include <cstdint>
#include <string>

#include "fuzz_util.hpp"
#include "voxfuse/errors.hpp"
#include "voxfuse/io.hpp"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  const std::string path = voxfuse::fuzz::scratch_dir() + "/input.dcm";
  voxfuse::fuzz::write_file(path, data, size);
  try {
    voxfuse::Volume v = voxfuse::read_volume(path);
    const uint64_t n = uint64_t(v.grid.dims[0]) * v.grid.dims[1] * v.grid.dims[2];
    if (v.bytes.size() != n * voxfuse::type_size(v.type)) __builtin_trap();
  } catch (const voxfuse::Error&) {
    // A clear error is the expected outcome for most inputs.
  }
  return 0;
}
