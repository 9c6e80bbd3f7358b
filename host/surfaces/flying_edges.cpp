// Flying-edges marching cubes on the device, one work item per x-row: inside bits (fe_bits),
// row counts (fe_counts), the row scan (mc_scan_rows), then vertices and triangles (fe_emit).
// The scalar reference is flying_edges_reference.cpp; both follow
// kernels/common/flying_edges.h.
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstring>
#include <limits>
#include <string>

#include "surfaces/mc_params.hpp"
#include "voxfuse/errors.hpp"
#include "voxfuse/memory.hpp"
#include "voxfuse/surfaces.hpp"

namespace voxfuse {

using mc_detail::kRowGroup;
using mc_detail::kScanGroup;

namespace {
// Device time of a finished command (the queue has profiling enabled).
double ms(const cl::Event& e) {
  return (e.getProfilingInfo<CL_PROFILING_COMMAND_END>() -
          e.getProfilingInfo<CL_PROFILING_COMMAND_START>()) *
         1e-6;
}

size_t round_up(size_t n, size_t m) {
  return (n + m - 1) / m * m;
}
}  // namespace

MarchingCubes::MarchingCubes(std::shared_ptr<Device> device) : device_(std::move(device)) {
  const std::string opts = "-DVF_MC_SCAN_GROUP=" + std::to_string(kScanGroup);
  if (device_->info().max_work_group_size < static_cast<size_t>(kScanGroup))
    throw Error("surfaces: " + device_->info().name + " allows work groups of " +
                std::to_string(device_->info().max_work_group_size) +
                " items, marching cubes needs " + std::to_string(kScanGroup));
  bits_ = device_->kernel("flying_edges.cl", "fe_bits", opts);
  counts_ = device_->kernel("flying_edges.cl", "fe_counts", opts);
  emit_ = device_->kernel("flying_edges.cl", "fe_emit", opts);
  scan_ = device_->kernel("mc_scan.cl", "mc_scan_rows", opts);
}

namespace {
// Non-finite values count as outside: just below the smaller of iso and the finite minimum,
// so no vertex or normal becomes NaN. A warning counts them.
std::vector<float> finite_copy(const std::vector<float>& values, float iso) {
  float lo = iso;
  for (float v : values)
    if (std::isfinite(v)) lo = std::min(lo, v);
  const float outside = std::nextafter(lo, -std::numeric_limits<float>::max());
  std::vector<float> finite = values;
  size_t bad = 0;
  for (float& v : finite)
    if (!std::isfinite(v)) v = outside, ++bad;
  warn("surfaces: " + std::to_string(bad) +
       " non-finite voxel value(s) (NaN or inf) treated as outside");
  return finite;
}
}  // namespace

Mesh MarchingCubes::extract(const Grid& grid, const std::vector<float>& values,
                            const SurfaceOptions& options) {
  const McParams p = mc_detail::make_params(grid, options, values.size());
  // The volume and the row buffers (inside bits, row counts and offsets), before allocating.
  const uint64_t n = values.size();
  const uint64_t bits = uint64_t(p.cells[1] + 1) * (p.cells[2] + 1) * p.row_words * 4;
  const uint64_t rows = (uint64_t(p.rows) + 1) * 16;
  require_memory("surfaces", 0, n * 4 + bits + 2 * rows, device_.get());
  device_->require_memory("surfaces", {{"marching-cubes volume", n * 4},
                                       {"marching-cubes inside bits", bits},
                                       {"marching-cubes row counts", rows},
                                       {"marching-cubes row offsets", rows}});
  // The caller's floats in place: no copy on a CPU device (the kernels only read them).
  auto wrap = [&](const std::vector<float>& v) {
    return device_->buffer(CL_MEM_READ_ONLY | CL_MEM_USE_HOST_PTR, v.size() * 4,
                           "marching-cubes volume", const_cast<float*>(v.data()));
  };
  bool nonfinite = false;
  Mesh mesh = run(grid, wrap(values), options, &nonfinite);
  if (!nonfinite) return mesh;
  require_memory("surfaces", n * 4, n * 4 + bits + 2 * rows, device_.get());
  const std::vector<float> finite = finite_copy(values, options.iso);
  return run(grid, wrap(finite), options, nullptr);
}

Mesh MarchingCubes::extract(const Grid& grid, const cl::Buffer& values,
                            const SurfaceOptions& options) {
  return run(grid, values, options, nullptr);
}

Mesh MarchingCubes::run(const Grid& grid, const cl::Buffer& values, const SurfaceOptions& options,
                        bool* nonfinite) {
  const McParams p = mc_detail::make_params(grid, options);
  Mesh mesh;
  return cl_guard("extracting a surface (kernels fe_*, mc_scan_rows)", [&] {
    auto& q = device_->queue();
    using clock = std::chrono::steady_clock;
    cl::Buffer params = device_->buffer(CL_MEM_READ_ONLY | CL_MEM_COPY_HOST_PTR, sizeof p,
                                        "marching-cubes parameters", const_cast<McParams*>(&p));
    const size_t sample_rows = size_t(p.cells[1] + 1) * (p.cells[2] + 1);
    cl::Buffer bits = device_->buffer(CL_MEM_READ_WRITE, sample_rows * p.row_words * 4,
                                      "marching-cubes inside bits");
    cl::Buffer counts =
        device_->buffer(CL_MEM_READ_WRITE, (size_t(p.rows) + 1) * 16, "marching-cubes row counts");
    cl::Buffer offsets =
        device_->buffer(CL_MEM_READ_WRITE, (size_t(p.rows) + 1) * 16, "marching-cubes row offsets");
    cl_int bad = 0;
    cl::Buffer bad_flag = device_->buffer(CL_MEM_READ_WRITE | CL_MEM_COPY_HOST_PTR, sizeof bad,
                                          "marching-cubes non-finite flag", &bad);
    const cl::NDRange group(kRowGroup);
    cl::Event ev[4];

    // Passes 1 and 2: inside bits of the sample rows, then each cell row's counts.
    bits_.setArg(0, values);
    bits_.setArg(1, params);
    bits_.setArg(2, bits);
    bits_.setArg(3, bad_flag);
    device_->launch(bits_, cl::NDRange(round_up(sample_rows, kRowGroup)), group, "kernel fe_bits",
                    &ev[0]);
    counts_.setArg(0, params);
    counts_.setArg(1, bits);
    counts_.setArg(2, counts);
    device_->launch(counts_, cl::NDRange(round_up(p.rows, kRowGroup)), group, "kernel fe_counts",
                    &ev[1]);

    // The row scan (its group is compiled in: a device that refuses it gets a clear error, not
    // a smaller group); read the totals to size the outputs.
    scan_.setArg(0, counts);
    scan_.setArg(1, offsets);
    scan_.setArg(2, static_cast<cl_uint>(p.rows));
    device_->launch_adaptive(
        kScanGroup, "kernel mc_scan_rows",
        [&](size_t) {
          q.enqueueNDRangeKernel(scan_, cl::NullRange, cl::NDRange(kScanGroup),
                                 cl::NDRange(kScanGroup), nullptr, &ev[2]);
        },
        kScanGroup);
    cl_uint totals[4] = {0, 0, 0, 0};
    q.enqueueReadBuffer(bad_flag, CL_FALSE, 0, sizeof bad, &bad);
    q.enqueueReadBuffer(offsets, CL_TRUE, size_t(p.rows) * 16, sizeof totals, totals);
    times_ = StepTimes{ms(ev[0]), ms(ev[1]), ms(ev[2]), 0, 0};
    if (bad && nonfinite) {
      *nonfinite = true;
      return mesh;
    }
    if (totals[1]) mc_detail::check_mesh_size(4294967296.0, 0);  // a 32-bit sum wrapped
    mc_detail::check_mesh_size(totals[0], totals[3]);
    if (totals[3] == 0) return mesh;  // no crossing: an empty mesh, not an error

    // Pass 3: each row's vertices and triangles, written once at the row's offsets, straight
    // into the mesh's arrays (CL_MEM_USE_HOST_PTR: no device copy on a CPU device; mapping
    // them afterwards is what makes the writes visible on any device).
    mesh.positions.resize(size_t(totals[0]) * 3);
    mesh.normals.resize(size_t(totals[0]) * 3);
    mesh.indices.resize(size_t(totals[3]) * 3);
    auto out = [&](void* data, size_t bytes, const char* what) {
      return device_->buffer(CL_MEM_WRITE_ONLY | CL_MEM_USE_HOST_PTR, bytes, what, data);
    };
    cl::Buffer pos = out(mesh.positions.data(), mesh.positions.size() * 4, "mesh positions");
    cl::Buffer nrm = out(mesh.normals.data(), mesh.normals.size() * 4, "mesh normals");
    cl::Buffer idx = out(mesh.indices.data(), mesh.indices.size() * 4, "mesh indices");
    int a = 0;
    for (const cl::Buffer* b : std::initializer_list<const cl::Buffer*>{&values, &params, &bits,
                                                                        &offsets, &pos, &nrm, &idx})
      emit_.setArg(a++, *b);
    device_->launch(emit_, cl::NDRange(round_up(p.rows, kRowGroup)), group, "kernel fe_emit",
                    &ev[3]);
    ev[3].wait();

    // Map the outputs back (the mapped region is the mesh's own memory where the device used
    // it in place; otherwise copy from it).
    const auto t0 = clock::now();
    auto fetch = [&](cl::Buffer& b, void* data, size_t bytes) {
      void* m = q.enqueueMapBuffer(b, CL_TRUE, CL_MAP_READ, 0, bytes);
      if (m != data) std::memcpy(data, m, bytes);
      q.enqueueUnmapMemObject(b, m);
    };
    fetch(pos, mesh.positions.data(), mesh.positions.size() * 4);
    fetch(nrm, mesh.normals.data(), mesh.normals.size() * 4);
    fetch(idx, mesh.indices.data(), mesh.indices.size() * 4);
    q.finish();
    times_.emit = ms(ev[3]);
    times_.read = std::chrono::duration<double, std::milli>(clock::now() - t0).count();
    return std::move(mesh);  // mesh lives outside the lambda: move, not copy
  });
}

}  // namespace voxfuse
