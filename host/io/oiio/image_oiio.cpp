// The OpenImageIO side of host/io/image_module.hpp: the only code that includes OpenImageIO.
// Colours stay straight, not premultiplied by alpha, both ways ("oiio:UnassociatedAlpha"),
// so OpenImageIO converts nothing.
#include <OpenImageIO/filesystem.h>
#include <OpenImageIO/imagebuf.h>
#include <OpenImageIO/imagebufalgo.h>
#include <OpenImageIO/imageio.h>

#include <algorithm>

#include "io/image_module.hpp"

namespace {

using voxfuse::image_module::Kind;
using voxfuse::image_module::Pixels;

OIIO::TypeDesc type_of(Kind k) {
  return k == Kind::Tiff16     ? OIIO::TypeDesc::UINT16
         : k == Kind::ExrFloat ? OIIO::TypeDesc::FLOAT
                               : OIIO::TypeDesc::UINT8;
}

OIIO::ImageSpec spec_of(const Pixels& px) {
  OIIO::ImageSpec spec(px.width, px.height, px.channels, type_of(px.kind));
  if (px.kind == Kind::Jpeg8) {
    spec.attribute("Compression", "jpeg:" + std::to_string(std::clamp(px.level, 1, 100)));
    return spec;
  }
  spec.channelnames = {"R", "G", "B", "A"};
  spec.channelnames.resize(std::min(px.channels, 4));
  if (px.channels >= 4) {
    spec.alpha_channel = 3;
    spec.attribute("oiio:UnassociatedAlpha", 1);
  }
  if (px.channels == 5) {
    spec.channelnames.push_back("Z");
    spec.z_channel = 4;
  }
  if (px.kind == Kind::Png8 && px.level >= 0)
    spec.attribute("png:compressionLevel", std::clamp(px.level, 0, 9));
  return spec;
}

// Open, write, close: each step reports through geterror().
std::string write_to(const std::string& name, const Pixels& px, OIIO::Filesystem::IOProxy* io) {
  auto out = OIIO::ImageOutput::create(name, io);
  if (!out) return "OpenImageIO cannot write this type: " + OIIO::geterror();
  if (!out->open(name, spec_of(px)) || !out->write_image(type_of(px.kind), px.data) ||
      !out->close()) {
    std::string msg = out->geterror();
    out->close();
    return "image write failed: " + (msg.empty() ? std::string("unknown error") : msg);
  }
  return "";
}

std::string write_file(const std::string& path, const Pixels& px) {
  return write_to(path, px, nullptr);
}

std::string encode(const Pixels& px, std::vector<unsigned char>& bytes) {
  OIIO::Filesystem::IOVecOutput vec(bytes);
  return write_to(px.kind == Kind::Jpeg8 ? "frame.jpg" : "frame.png", px, &vec);
}

std::string read_file(const std::string& path, std::vector<float>& px, int& width, int& height,
                      std::vector<std::string>& names) {
  OIIO::ImageSpec config;
  config.attribute("oiio:UnassociatedAlpha", 1);
  auto in = OIIO::ImageInput::open(path, &config);
  if (!in) return "cannot read image: " + OIIO::geterror();
  const OIIO::ImageSpec& spec = in->spec();
  width = spec.width, height = spec.height;
  px.resize(size_t(width) * height * spec.nchannels);
  if (!in->read_image(0, 0, 0, spec.nchannels, OIIO::TypeDesc::FLOAT, px.data()))
    return "image read failed: " + in->geterror();
  names.clear();
  for (int c = 0; c < spec.nchannels; ++c) names.push_back(spec.channel_name(c));
  in->close();
  return "";
}

bool draw_text(float* rgba, int width, int height, int x, int y, const std::string& text, int size,
               const std::string& font, const float colour[4]) {
  OIIO::ImageSpec spec(width, height, 4, OIIO::TypeDesc::FLOAT);
  OIIO::ImageBuf buf(spec, rgba);  // wraps the caller's pixels: the text lands in place
  return OIIO::ImageBufAlgo::render_text(buf, x, y, text, size, font,
                                         OIIO::cspan<float>(colour, 4));
}

const voxfuse::image_module::Api kApi = {voxfuse::image_module::kAbi, write_file, encode, read_file,
                                         draw_text};

}  // namespace

extern "C" __attribute__((visibility("default"))) const voxfuse::image_module::Api*
voxfuse_image_module() {
  return &kApi;
}
