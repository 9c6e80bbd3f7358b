// What voxfuse asks of OpenImageIO, as one table of functions (host/io/oiio/image_oiio.cpp).
// OpenImageIO brings about 260 shared libraries, whose loading took 0.22 s of every process
// on a 2-core AMD EPYC: a shared libvoxfuse therefore loads the table from its own module,
// libvoxfuse_images.so beside it, the first time an image is written, encoded, read or
// labelled (VOXFUSE_IMAGE_MODULE). A static libvoxfuse has the table linked in, and so have
// the sanitizer and fuzzing builds, shared or not: GCC 12's LeakSanitizer faults at exit in
// some processes that loaded the module. Nothing crosses the table but plain pixels, and
// every error comes back as its message ("" on success).
#pragma once

#include <string>
#include <vector>

namespace voxfuse::image_module {

// The file or stream types, each with its pixel type.
enum class Kind : int {
  Png8,      // 8-bit RGBA (or RGB)
  Tiff16,    // 16-bit RGBA
  ExrFloat,  // float RGBA, or RGBA + Z with 5 channels
  Jpeg8,     // 8-bit RGB
};

// Channel-interleaved pixels in the kind's type; `level`: PNG's zlib level (0-9) or JPEG's
// quality (1-100), -1 for the default.
struct Pixels {
  int width = 0, height = 0, channels = 0;
  Kind kind = Kind::Png8;
  const void* data = nullptr;
  int level = -1;
};

struct Api {
  int abi;  // kAbi of the build that made the module
  // Writes px to the file at path (its type from `kind`, straight alpha).
  std::string (*write_file)(const std::string& path, const Pixels& px);
  // Encodes px into memory.
  std::string (*encode)(const Pixels& px, std::vector<unsigned char>& bytes);
  // Reads any image into float pixels with its channel names, straight alpha.
  std::string (*read_file)(const std::string& path, std::vector<float>& px, int& width, int& height,
                           std::vector<std::string>& channel_names);
  // Draws `text` into float RGBA pixels in place (font: a file path); false when it cannot.
  bool (*draw_text)(float* rgba, int width, int height, int x, int y, const std::string& text,
                    int size, const std::string& font, const float colour[4]);
};
inline constexpr int kAbi = 1;

// The table: loaded on first use (VOXFUSE_IMAGE_MODULE; a one-line voxfuse::Error naming the
// module when it cannot be), or the one linked in.
const Api& api();

}  // namespace voxfuse::image_module

// The module's one entry point.
extern "C" const voxfuse::image_module::Api* voxfuse_image_module();
