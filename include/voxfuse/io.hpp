// Readers and writers: NIfTI-1/2 through nifti_clib, headerless raw with a spec or a JSON
// sidecar, and images through OpenImageIO. No algorithm reads or writes a file itself.
#pragma once

#include <array>
#include <cstdint>
#include <functional>
#include <optional>
#include <string>
#include <vector>

#include "voxfuse/volume.hpp"

namespace voxfuse {

/// Layout of a headerless raw volume (.raw, .rawb, optionally .gz).
struct RawSpec {
  std::array<int64_t, 3> dims = {0, 0, 0};
  DataType type = DataType::U8;
  std::array<double, 3> spacing = {1, 1, 1};
  bool big_endian = false;
  uint64_t header_bytes = 0;  ///< bytes to skip before the voxels
};

/// Parses "--raw" style text: "91x109x91:u8[:2x2x2][:be]" (optional parts in any order:
/// spacing as one value or three, be/le, skip=BYTES for header_bytes). Throws Error.
RawSpec parse_raw_spec(const std::string& text);
/// Reads a sidecar JSON ({"dims":[..],"type":"u8","spacing":[..],"endian":"big",
/// "header_bytes":0}; spacing, endian and header_bytes optional).
RawSpec read_raw_sidecar(const std::string& json_path);
/// The sidecar path for a raw file: FILE.json, or FILE without .gz/.raw/.rawb + .json.
std::optional<std::string> find_raw_sidecar(const std::string& raw_path);

bool is_nifti_path(const std::string& path);
bool is_raw_path(const std::string& path);

/// Reads a 3D NIfTI-1/2 file or pair, or an ANALYZE 7.5 pair, from exactly the files named:
/// values as stored (NaN and inf kept), the affine by NIfTI's rule (sform, qform, pixdim) or
/// SPM's ANALYZE origin, and the xform codes. Throws Error "PATH: problem".
Volume read_nifti(const std::string& path);
Volume read_raw(const std::string& path, const RawSpec& spec);
/// Reads any supported volume; a raw file takes spec, else its sidecar. Throws Error
/// "PATH: problem" on any failure.
Volume read_volume(const std::string& path, const std::optional<RawSpec>& spec = std::nullopt);

/// Writes a NIfTI-1 (.nii or .nii.gz): the grid's affine as the sform with its sform_code,
/// and as the qform its nearest rigid transform (the polar decomposition's rotation, the
/// spacing as voxel sizes, agreeing with the sform at the grid's centre; the same transform
/// when the affine has no shear) with its qform_code. A grid without codes whose affine is
/// more than its spacing gets sform_code 1. The file appears atomically (written to a
/// temporary name, renamed on success).
/// Supported types: u8, i16, u16, i32, f32.
void write_nifti(const std::string& path, const Volume& volume);
/// Writes a 4D NIfTI holding one 3D frame per element of frames (same grid and type).
void write_nifti_4d(const std::string& path, const std::vector<Volume>& frames);

/// An RGBA float image, optionally with a depth channel; row 0 is the top.
struct Image {
  int width = 0, height = 0;
  std::vector<float> rgba;   ///< width*height*4, linear [0,1]
  std::vector<float> depth;  ///< empty or width*height
};

/// Writes PNG (8-bit), TIFF (16-bit) or EXR (float RGBA + Z) by extension, atomically.
void write_image(const std::string& path, const Image& image);
/// The same image as write_image's 8-bit PNG, in memory (zlib level `compression`, 0-9).
std::vector<unsigned char> encode_png(const Image& image, int compression = 1);
/// The image as baseline JPEG in memory (`quality` 1-100), its straight colour composited
/// over black (JPEG has no alpha).
std::vector<unsigned char> encode_jpeg(const Image& image, int quality = 85);
/// Reads an image into RGBA float (for tests and references).
Image read_image(const std::string& path);

/// Runs write(tmp) with a temporary path beside `path` keeping its extension(s), then renames
/// it onto `path`; the temporary is removed if write throws. The first call installs a
/// handler for SIGINT, SIGTERM and SIGHUP, each only while its disposition is the default,
/// that removes every temporary still being written and re-raises the signal; a program that
/// handles or ignores these signals itself keeps its own disposition.
void write_atomically(const std::string& path,
                      const std::function<void(const std::string&)>& write);

}  // namespace voxfuse
