// Resampling onto a reference grid on the device (kernels/resample.cl) and its scalar
// reference.
#include "voxfuse/resample.hpp"

#include <cmath>
#include <limits>

#include "common/resample_shared.h"
#include "voxfuse/affine.hpp"
#include "voxfuse/errors.hpp"

namespace voxfuse {

static_assert(sizeof(ResampleParams) == 96, "ResampleParams must match the OpenCL layout");

Interpolation parse_interpolation(const std::string& name) {
  if (name == "trilinear") return Interpolation::Trilinear;
  if (name == "sinc") return Interpolation::Sinc;
  throw Error("interpolation: \"" + name + "\" (trilinear or sinc)");
}

std::array<double, 12> reference_to_source(const Grid& reference, const Grid& source) {
  const Affine m = affine_multiply(affine_inverse(source.affine), reference.affine);
  std::array<double, 12> r{};
  for (int i = 0; i < 12; ++i) r[i] = m[i];
  return r;
}

namespace {

const std::string& name_of(const Volume& v) {
  static const std::string unnamed = "(unnamed volume)";
  return v.source.empty() ? unnamed : v.source;
}

ResampleParams make_params(const Volume& source, const Grid& reference, Interpolation method) {
  for (const Grid* g : {&source.grid, &reference})
    if (const char* fault = affine_fault(g->affine))
      throw Error(name_of(source) + ": resampling: " + (g == &reference ? "the reference" : "its") +
                  " affine " + fault);
  for (const Grid* g : {&source.grid, &reference})
    for (int a = 0; a < 3; ++a)
      if (g->dims[a] < 1 || g->dims[a] > std::numeric_limits<int32_t>::max() / 2)
        throw Error(name_of(source) + ": resampling: grid dimension " + std::to_string(g->dims[a]) +
                    " out of range");
  ResampleParams p{};
  const auto m = reference_to_source(reference, source.grid);
  for (int i = 0; i < 12; ++i) p.m[i] = static_cast<float>(m[i]);
  for (int a = 0; a < 3; ++a) {
    p.src_dims[a] = static_cast<vf_int>(source.grid.dims[a]);
    p.ref_dims[a] = static_cast<vf_int>(reference.dims[a]);
  }
  p.method = method == Interpolation::Sinc ? VF_RESAMPLE_SINC : VF_RESAMPLE_TRILINEAR;
  return p;
}

// The source as floats, NaN and inf as 0.
std::vector<float> finite_values(const Volume& source) {
  std::vector<float> v = source.to_float();
  for (float& x : v)
    if (!std::isfinite(x)) x = 0.0f;
  return v;
}

Resampled empty_on(const Grid& reference) {
  Resampled r;
  r.values.grid = reference;
  r.values.type = DataType::F32;
  r.values.bytes.resize(size_t(reference.voxels()) * 4);
  r.valid.resize(size_t(reference.voxels()));
  return r;
}

}  // namespace

Resampled resample(Device& device, const Volume& source, const Grid& reference,
                   Interpolation method) {
  const ResampleParams p = make_params(source, reference, method);
  const std::vector<float> src = finite_values(source);
  const uint64_t n = uint64_t(reference.voxels());
  device.require_memory("resampling " + name_of(source),
                        {{"source", src.size() * 4}, {"values", n * 4}, {"validity", n}});
  Resampled r = empty_on(reference);
  r.values.source = source.source;
  cl_guard("resampling " + name_of(source) + " (kernel resample)", [&] {
    cl::Kernel k = device.kernel("resample.cl", "resample");
    cl::Buffer in = device.buffer(CL_MEM_READ_ONLY | CL_MEM_COPY_HOST_PTR, src.size() * 4,
                                  "resampling source", const_cast<float*>(src.data()));
    cl::Buffer params = device.buffer(CL_MEM_READ_ONLY | CL_MEM_COPY_HOST_PTR, sizeof p,
                                      "resampling parameters", const_cast<ResampleParams*>(&p));
    cl::Buffer out = device.buffer(CL_MEM_WRITE_ONLY, n * 4, "resampled values");
    cl::Buffer valid = device.buffer(CL_MEM_WRITE_ONLY, n, "resampled validity");
    k.setArg(0, in);
    k.setArg(1, params);
    k.setArg(2, out);
    k.setArg(3, valid);
    // Rows of 32 work items: PoCL vectorises a work group along x.
    const size_t row = 32, gx = (size_t(p.ref_dims[0]) + row - 1) / row * row;
    cl::Event done;
    device.launch(k, cl::NDRange(gx, p.ref_dims[1], p.ref_dims[2]), cl::NDRange(row, 1, 1),
                  "kernel resample", &done);
    auto& q = device.queue();
    q.enqueueReadBuffer(out, CL_TRUE, 0, n * 4, r.values.bytes.data());
    q.enqueueReadBuffer(valid, CL_TRUE, 0, n, r.valid.data());
    r.kernel_ms = double(done.getProfilingInfo<CL_PROFILING_COMMAND_END>() -
                         done.getProfilingInfo<CL_PROFILING_COMMAND_START>()) *
                  1e-6;
  });
  return r;
}

Resampled resample_reference(const Volume& source, const Grid& reference, Interpolation method) {
  const ResampleParams p = make_params(source, reference, method);
  const std::vector<float> src = finite_values(source);
  Resampled r = empty_on(reference);
  r.values.source = source.source;
  float* out = reinterpret_cast<float*>(r.values.bytes.data());
  int64_t o = 0;
  for (vf_int k = 0; k < p.ref_dims[2]; ++k)
    for (vf_int j = 0; j < p.ref_dims[1]; ++j)
      for (vf_int i = 0; i < p.ref_dims[0]; ++i, ++o) {
        int inside = 0;
        out[o] = vf_resample_voxel(&p, src.data(), i, j, k, &inside);
        r.valid[size_t(o)] = uint8_t(inside);
      }
  return r;
}

}  // namespace voxfuse
