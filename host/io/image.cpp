// Image output and input through OpenImageIO (host/io/image_module.hpp): PNG 8-bit RGBA,
// TIFF 16-bit RGBA, EXR float RGBA plus Z. Values in [0, 1] are quantized as they are (no
// transfer curve is applied), and colours are straight, not premultiplied by alpha, in memory
// and in every file. The checks come first, so a bad image never loads OpenImageIO.
#include <algorithm>
#include <cmath>
#include <limits>

#include "io/image_module.hpp"
#include "io_util.hpp"
#include "voxfuse/errors.hpp"
#include "voxfuse/io.hpp"

namespace voxfuse {

using image_module::Kind;
using image_module::Pixels;
using io_detail::ends_with;

namespace {

// The file type, from the extension (OpenImageIO would guess, but we allow only three).
Kind format_of(const std::string& path) {
  if (ends_with(path, ".png")) return Kind::Png8;
  if (ends_with(path, ".tif") || ends_with(path, ".tiff")) return Kind::Tiff16;
  if (ends_with(path, ".exr")) return Kind::ExrFloat;
  throw Error(path + ": unsupported image type (expected .png, .tif, .tiff or .exr)");
}

// Clamped, rounded quantization of [0, 1] floats to an unsigned integer type.
template <class T>
std::vector<T> quantize(const std::vector<float>& v) {
  const double top = double(std::numeric_limits<T>::max());
  std::vector<T> out(v.size());
  for (size_t i = 0; i < v.size(); ++i) {
    float x = std::isnan(v[i]) ? 0.0f : std::clamp(v[i], 0.0f, 1.0f);
    out[i] = T(std::lround(x * top));
  }
  return out;
}

// Writes one image file at tmp (the atomic writer renames it); errors name path.
void write_file(const std::string& path, const std::string& tmp, const Image& image, Kind fmt) {
  // Channels: RGBA always, plus Z for EXR when there is depth (PNG and TIFF drop it).
  const int w = image.width, h = image.height;
  const bool with_z = fmt == Kind::ExrFloat && !image.depth.empty();
  Pixels px;
  px.width = w, px.height = h, px.channels = with_z ? 5 : 4, px.kind = fmt;

  // Pixel buffer in the file's own type, channel-interleaved.
  std::vector<float> pixels;
  const std::vector<float>* src = &image.rgba;
  if (with_z) {
    pixels.resize(size_t(w) * h * 5);
    for (size_t p = 0; p < size_t(w) * h; ++p) {
      std::copy_n(&image.rgba[4 * p], 4, &pixels[5 * p]);
      pixels[5 * p + 4] = image.depth[p];
    }
    src = &pixels;
  }
  std::vector<uint8_t> px8;
  std::vector<uint16_t> px16;
  px.data = src->data();
  if (fmt == Kind::Png8) px.data = (px8 = quantize<uint8_t>(*src)).data();
  if (fmt == Kind::Tiff16) px.data = (px16 = quantize<uint16_t>(*src)).data();
  const std::string error = image_module::api().write_file(tmp, px);
  if (!error.empty()) throw Error(path + ": " + error);
}

}  // namespace

// Checks the buffer sizes against width x height before anything touches the disk.
void write_image(const std::string& path, const Image& image) {
  const Kind fmt = format_of(path);
  const size_t n = size_t(std::max(image.width, 0)) * size_t(std::max(image.height, 0));
  if (image.width <= 0 || image.height <= 0)
    throw Error(path + ": image size " + std::to_string(image.width) + "x" +
                std::to_string(image.height) + " is empty");
  if (image.rgba.size() != 4 * n)
    throw Error(path + ": " + std::to_string(image.rgba.size()) + " RGBA values for a " +
                std::to_string(image.width) + "x" + std::to_string(image.height) + " image");
  if (!image.depth.empty() && image.depth.size() != n)
    throw Error(path + ": " + std::to_string(image.depth.size()) + " depth values for " +
                std::to_string(n) + " pixels");
  write_atomically(path, [&](const std::string& tmp) { write_file(path, tmp, image, fmt); });
}

namespace {

// The checks both encoders make of the image they are given.
void check_rgba(const char* what, const Image& image) {
  if (image.width <= 0 || image.height <= 0 ||
      image.rgba.size() != size_t(image.width) * size_t(image.height) * 4)
    throw Error(std::string(what) + ": image size " + std::to_string(image.width) + "x" +
                std::to_string(image.height) + " with " + std::to_string(image.rgba.size()) +
                " RGBA values");
}

// 8-bit pixels of `channels` channels encoded into memory as `kind`.
std::vector<unsigned char> encode_in_memory(const char* what, const Image& image, int channels,
                                            Kind kind, int level,
                                            const std::vector<uint8_t>& bytes8) {
  Pixels px;
  px.width = image.width, px.height = image.height, px.channels = channels, px.kind = kind;
  px.data = bytes8.data(), px.level = level;
  std::vector<unsigned char> bytes;
  const std::string error = image_module::api().encode(px, bytes);
  if (!error.empty()) throw Error(std::string(what) + ": " + error);
  return bytes;
}

}  // namespace

std::vector<unsigned char> encode_png(const Image& image, int compression) {
  check_rgba("encode_png", image);
  // as write_image's PNG
  return encode_in_memory("encode_png", image, 4, Kind::Png8, std::clamp(compression, 0, 9),
                          quantize<uint8_t>(image.rgba));
}

std::vector<unsigned char> encode_jpeg(const Image& image, int quality) {
  check_rgba("encode_jpeg", image);
  // JPEG has no alpha: the straight colour goes over black (what a page draws it on).
  const size_t n = size_t(image.width) * size_t(image.height);
  std::vector<float> rgb(3 * n);
  for (size_t i = 0; i < n; ++i) {
    const float a0 = image.rgba[4 * i + 3];
    const float a = a0 > 0.0f ? std::min(a0, 1.0f) : 0.0f;  // NaN: 0
    for (int c = 0; c < 3; ++c) rgb[3 * i + c] = image.rgba[4 * i + c] * a;
  }
  return encode_in_memory("encode_jpeg", image, 3, Kind::Jpeg8, std::clamp(quality, 1, 100),
                          quantize<uint8_t>(rgb));
}

// Reads any file OpenImageIO can open into straight RGBA floats (and depth from a Z channel).
Image read_image(const std::string& path) {
  std::vector<float> px;
  std::vector<std::string> names;
  int w = 0, h = 0;
  const std::string error = image_module::api().read_file(path, px, w, h, names);
  if (!error.empty()) throw Error(path + ": " + error);
  const int nch = int(names.size());
  // Map the channels: by name where named, else gray / gray+alpha / RGB / RGBA by count.
  auto find = [&](const char* name) {
    for (int c = 0; c < nch; ++c)
      if (names[c] == name) return c;
    return -1;
  };
  int r = find("R"), g = find("G"), b = find("B"), a = find("A"), z = find("Z");
  if (r < 0) {
    r = 0, g = nch >= 3 ? 1 : 0, b = nch >= 3 ? 2 : 0;
    a = nch == 2 ? 1 : nch >= 4 ? 3 : -1;
  }
  if (g < 0) g = r;
  if (b < 0) b = r;
  // Gather into RGBA; a missing alpha reads as opaque.
  Image img;
  img.width = w, img.height = h;
  img.rgba.resize(size_t(w) * h * 4);
  if (z >= 0) img.depth.resize(size_t(w) * h);
  for (size_t p = 0; p < size_t(w) * h; ++p) {
    const float* s = &px[p * nch];
    img.rgba[4 * p + 0] = s[r];
    img.rgba[4 * p + 1] = s[g];
    img.rgba[4 * p + 2] = s[b];
    img.rgba[4 * p + 3] = a >= 0 ? s[a] : 1.0f;
    if (z >= 0) img.depth[p] = s[z];
  }
  return img;
}

}  // namespace voxfuse
