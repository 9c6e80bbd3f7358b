// Uses an installed voxfuse as a user would: a small phantom rendered to an image on the
// default device, a bad file refused with a voxfuse::Error, and the user's own OpenCL C++
// code without exceptions (voxfuse's headers leave CL_HPP_ENABLE_EXCEPTIONS alone).
#include <cstdio>
#include <string>
#include <voxfuse/device.hpp>
#include <voxfuse/errors.hpp>
#include <voxfuse/io.hpp>
#include <voxfuse/phantom.hpp>
#include <voxfuse/render.hpp>
#include <voxfuse/volume.hpp>

#ifdef CL_HPP_ENABLE_EXCEPTIONS
#error "voxfuse's headers turned on the OpenCL C++ exceptions of the including code"
#endif

namespace {

int fail(const std::string& what) {
  std::fprintf(stderr, "consumer: %s\n", what.c_str());
  return 1;
}

}  // namespace

int main(int argc, char** argv) {
  if (argc != 2) return fail("usage: consumer OUT.png");
  try {
    auto device = voxfuse::Device::open();
    // The user's own OpenCL call: an error comes back as a code, not as an exception.
    cl_int err = CL_SUCCESS;
    cl::Buffer empty(device->context(), CL_MEM_READ_WRITE, 0, nullptr, &err);
    if (err == CL_SUCCESS) return fail("a zero-size cl::Buffer was accepted");

    voxfuse::PhantomParams pp;
    pp.dims = {24, 22, 28};
    pp.supersample = 1;
    const voxfuse::Phantom ph = voxfuse::make_phantom(pp);
    voxfuse::VolumeRenderer renderer(device, ph.study.grid, voxfuse::planar_floats(ph.fractions),
                                     voxfuse::kPhantomTissues);
    voxfuse::RenderSettings st;
    st.width = st.height = 48;
    st.fusion = voxfuse::Fusion::Composed;
    st.materials = voxfuse::phantom_materials();
    const voxfuse::Image image = renderer.render(st);
    // On the opaque black background, the kidney's pixels are the coloured ones.
    int coloured = 0;
    for (size_t i = 0; i + 3 < image.rgba.size(); i += 4)
      coloured += image.rgba[i] + image.rgba[i + 1] + image.rgba[i + 2] > 0.05f;
    if (image.width != 48 || image.height != 48 || coloured < 48)
      return fail("the phantom rendered blank (" + std::to_string(coloured) + " coloured pixels)");
    voxfuse::write_image(argv[1], image);

    try {
      voxfuse::read_volume(std::string(argv[1]) + ".no-such-file.nii");
      return fail("a missing file was read");
    } catch (const voxfuse::Error& e) {
      if (std::string(e.what()).find("no-such-file") == std::string::npos)
        return fail(std::string("the error does not name the file: ") + e.what());
    }
    std::printf("consumer: %s, %dx%d image, %d coloured pixels, on %s\n", argv[1], image.width,
                image.height, coloured, device->describe().c_str());
    return 0;
  } catch (const std::exception& e) {
    return fail(e.what());
  }
}
