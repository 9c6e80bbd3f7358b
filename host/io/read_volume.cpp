// read_volume: picks the reader from the file name (NIfTI, DICOM, or raw with a spec or
// sidecar).
#include <filesystem>

#include "io_util.hpp"
#include "voxfuse/dicom.hpp"
#include "voxfuse/errors.hpp"
#include "voxfuse/io.hpp"

namespace voxfuse {

using io_detail::ends_with;

// NIfTI by name: single files, compressed or not, and .hdr/.img pairs.
bool is_nifti_path(const std::string& path) {
  return ends_with(path, ".nii") || ends_with(path, ".nii.gz") || ends_with(path, ".hdr") ||
         ends_with(path, ".hdr.gz");
}

// Headerless raw: .raw or .rawb (the BrainWeb spelling), optionally gzip-compressed.
bool is_raw_path(const std::string& path) {
  for (const char* ext : {".raw", ".rawb", ".raw.gz", ".rawb.gz"}) {
    if (ends_with(path, ext)) return true;
  }
  return false;
}

Volume read_volume(const std::string& path, const std::optional<RawSpec>& spec) {
  std::error_code ec;
  if (is_nifti_path(path)) {
    if (!std::filesystem::exists(path, ec)) throw Error(path + ": no such file");
    return read_nifti(path);
  }
  // DICOM: a folder, DICOMDIR or DICOM file, optionally with "#SERIES" (a raw spec wins).
  if (!spec && is_dicom_input(path)) return read_dicom(path);
  if (!std::filesystem::exists(path, ec)) throw Error(path + ": no such file");
  // A raw file takes the given spec first, else its sidecar; an explicit spec also lets
  // any other extension be read as raw.
  if (spec) return read_raw(path, *spec);
  if (is_raw_path(path)) {
    if (auto sidecar = find_raw_sidecar(path)) return read_raw(path, read_raw_sidecar(*sidecar));
    throw Error(path + ": raw file without a layout: give DIMS:TYPE[:SPACING][:be] or a sidecar " +
                path + ".json");
  }
  throw Error(path +
              ": unknown file type (expected .nii, .nii.gz, .raw or .rawb, optionally .gz, or "
              "DICOM: a folder, DICOMDIR or .dcm file, optionally #SERIES)");
}

}  // namespace voxfuse
