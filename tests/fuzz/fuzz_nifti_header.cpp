// Fuzzes the NIfTI-1/2 reader (read_volume on a .nii file holding the input bytes): it must
// throw voxfuse::Error or return a volume whose bytes match its dims and type, never crash,
// hang or allocate more than the file can hold. nifti_clib reads only from files, so each
// input is written to a scratch .nii first.
#include <cstdint>
#include <string>

#include "fuzz_util.hpp"
#include "voxfuse/errors.hpp"
#include "voxfuse/io.hpp"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  const std::string path = voxfuse::fuzz::scratch_dir() + "/input.nii";
  voxfuse::fuzz::write_file(path, data, size);
  try {
    voxfuse::Volume v = voxfuse::read_volume(path);
    const uint64_t n = uint64_t(v.grid.dims[0]) * v.grid.dims[1] * v.grid.dims[2];
    // The voxels come from the file: at most twice its size (int8 is widened to i16).
    if (v.bytes.size() != n * voxfuse::type_size(v.type) || v.bytes.size() > 2 * size)
      __builtin_trap();
  } catch (const voxfuse::Error&) {
    // A clear error is the expected outcome for most inputs.
  }
  return 0;
}
