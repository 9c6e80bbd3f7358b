// Marching cubes on the device: classification (mc_inside, mc_cells, mc_block_sums), block scan
// (mc_scan_blocks),
// then vertex and triangle output (mc_vertices, mc_triangles). The scalar reference is
// mc_reference.cpp; both follow kernels/common/mc_shared.h.
#include <algorithm>
#include <cmath>
#include <limits>
#include <string>

#include "surfaces/mc_params.hpp"
#include "voxfuse/errors.hpp"
#include "voxfuse/memory.hpp"
#include "voxfuse/surfaces.hpp"

namespace voxfuse {

using mc_detail::kChunk;
using mc_detail::kGroup;
using mc_detail::kScanGroup;

namespace {
// Device time of a finished command (the queue has profiling enabled).
double ms(const cl::Event& e) {
  return (e.getProfilingInfo<CL_PROFILING_COMMAND_END>() -
          e.getProfilingInfo<CL_PROFILING_COMMAND_START>()) *
         1e-6;
}
}  // namespace

MarchingCubes::MarchingCubes(std::shared_ptr<Device> device) : device_(std::move(device)) {
  const std::string opts = "-DVF_MC_GROUP=" + std::to_string(kGroup) +
                           " -DVF_MC_CHUNK=" + std::to_string(kChunk) +
                           " -DVF_MC_SCAN_GROUP=" + std::to_string(kScanGroup);
  if (device_->info().max_work_group_size < static_cast<size_t>(kScanGroup))
    throw Error("surfaces: " + device_->info().name + " allows work groups of " +
                std::to_string(device_->info().max_work_group_size) +
                " items, marching cubes needs " + std::to_string(kScanGroup));
  inside_ = device_->kernel("mc_cells.cl", "mc_inside", opts);
  cells_ = device_->kernel("mc_cells.cl", "mc_cells", opts);
  block_sums_ = device_->kernel("mc_cells.cl", "mc_block_sums", opts);
  scan_ = device_->kernel("mc_scan.cl", "mc_scan_blocks", opts);
  vertices_ = device_->kernel("mc_triangles.cl", "mc_vertices", opts);
  triangles_ = device_->kernel("mc_triangles.cl", "mc_triangles", opts);
}

Mesh MarchingCubes::extract(const Grid& grid, const std::vector<float>& values,
                            const SurfaceOptions& options) {
  mc_detail::make_params(grid, options);  // checks the grid before allocating
  if (values.size() != static_cast<size_t>(grid.voxels()))
    throw Error("surfaces: " + std::to_string(values.size()) + " values for a grid of " +
                std::to_string(grid.voxels()) + " voxels");
  // Non-finite values count as outside: just below the smaller of iso and the finite minimum,
  // so no vertex or normal becomes NaN. A warning counts them.
  std::vector<float> finite;
  const std::vector<float>* vals = &values;
  const size_t bad = static_cast<size_t>(
      std::count_if(values.begin(), values.end(), [](float v) { return !std::isfinite(v); }));
  if (bad) {
    float lo = options.iso;
    for (float v : values)
      if (std::isfinite(v)) lo = std::min(lo, v);
    const float outside = std::nextafter(lo, -std::numeric_limits<float>::max());
    finite = values;
    for (float& v : finite)
      if (!std::isfinite(v)) v = outside;
    vals = &finite;
    warn("surfaces: " + std::to_string(bad) +
         " non-finite voxel value(s) (NaN or inf) treated as outside");
  }
  // The volume, the per-cell cases and vertex bases and the inside bits, before allocating.
  const uint64_t n = values.size();
  require_memory("surfaces", bad ? n * 4 : 0, n * 10, device_.get());
  device_->require_memory("surfaces", {{"marching-cubes volume", n * 4},
                                       {"marching-cubes cases", n},
                                       {"marching-cubes vertex bases", n * 4},
                                       {"marching-cubes inside bits", n}});
  cl::Buffer vol = device_->buffer(CL_MEM_READ_ONLY | CL_MEM_COPY_HOST_PTR, vals->size() * 4,
                                   "marching-cubes volume", const_cast<float*>(vals->data()));
  return extract(grid, vol, options);
}

Mesh MarchingCubes::extract(const Grid& grid, const cl::Buffer& values,
                            const SurfaceOptions& options) {
  McParams p = mc_detail::make_params(grid, options);
  Mesh mesh;
  return cl_guard("extracting a surface (kernels mc_*)", [&] {
    auto& q = device_->queue();
    cl::Buffer params = device_->buffer(CL_MEM_READ_ONLY | CL_MEM_COPY_HOST_PTR, sizeof p,
                                        "marching-cubes parameters", &p);
    cl::Buffer cases = device_->buffer(CL_MEM_READ_WRITE, p.cell_count, "marching-cubes cases");
    cl::Buffer sums = device_->buffer(CL_MEM_READ_WRITE, (p.blocks + 1) * sizeof(cl_uint2),
                                      "marching-cubes block sums");
    const cl::NDRange blocks(static_cast<size_t>(p.blocks) * kGroup), group(kGroup);
    // The block kernels' group sizes are compiled in (their blocks and scans depend on them):
    // a device that refuses one gets a clear error, not a smaller group.
    auto fixed = [&](cl::Kernel& k, const cl::NDRange& global, const cl::NDRange& local,
                     const std::string& what, cl::Event* e) {
      device_->launch_adaptive(
          local[0], what,
          [&](size_t) { q.enqueueNDRangeKernel(k, cl::NullRange, global, local, nullptr, e); },
          local[0]);
    };

    // Step 1: inside bits of the padded samples, the cells' cases, then each block's totals.
    cl::Event ev[6];
    {
      cl::Buffer inside = device_->buffer(
          CL_MEM_READ_WRITE, size_t(p.cells[0] + 1) * (p.cells[1] + 1) * (p.cells[2] + 1),
          "marching-cubes inside bits");
      inside_.setArg(0, values);
      inside_.setArg(1, params);
      inside_.setArg(2, inside);
      device_->launch(inside_, cl::NDRange(p.cells[0] + 1, p.cells[1] + 1, p.cells[2] + 1),
                      cl::NullRange, "kernel mc_inside", &ev[5]);
      cells_.setArg(0, params);
      cells_.setArg(1, inside);
      cells_.setArg(2, cases);
      device_->launch(cells_, cl::NDRange(p.cells[0], p.cells[1], p.cells[2]), cl::NullRange,
                      "kernel mc_cells", &ev[0]);
    }
    block_sums_.setArg(0, params);
    block_sums_.setArg(1, cases);
    block_sums_.setArg(2, sums);
    fixed(block_sums_, blocks, group, "kernel mc_block_sums", &ev[4]);

    // Step 2: block totals -> offsets; read the grand totals to size the outputs.
    scan_.setArg(0, sums);
    scan_.setArg(1, static_cast<cl_uint>(p.blocks));
    fixed(scan_, cl::NDRange(kScanGroup), cl::NDRange(kScanGroup), "kernel mc_scan_blocks", &ev[1]);
    cl_uint totals[2] = {0, 0};
    q.enqueueReadBuffer(sums, CL_TRUE, p.blocks * sizeof(cl_uint2), sizeof totals, totals);
    times_ = StepTimes{ms(ev[5]) + ms(ev[0]), ms(ev[4]) + ms(ev[1]), 0, 0};
    if (totals[1] == 0) return mesh;  // no crossing: an empty mesh, not an error
    mesh.positions.resize(size_t(totals[0]) * 3);
    mesh.normals.resize(size_t(totals[0]) * 3);
    mesh.indices.resize(size_t(totals[1]) * 3);

    // Step 3: the shared vertices, then the triangles that index them.
    cl::Buffer vbase =
        device_->buffer(CL_MEM_READ_WRITE, size_t(p.cell_count) * 4, "marching-cubes vertex bases");
    cl::Buffer pos =
        device_->buffer(CL_MEM_WRITE_ONLY, mesh.positions.size() * 4, "mesh positions");
    cl::Buffer nrm = device_->buffer(CL_MEM_WRITE_ONLY, mesh.normals.size() * 4, "mesh normals");
    cl::Buffer idx = device_->buffer(CL_MEM_WRITE_ONLY, mesh.indices.size() * 4, "mesh indices");
    int a = 0;
    for (const cl::Buffer* b : std::initializer_list<const cl::Buffer*>{&values, &params, &cases,
                                                                        &sums, &vbase, &pos, &nrm})
      vertices_.setArg(a++, *b);
    fixed(vertices_, blocks, group, "kernel mc_vertices", &ev[2]);
    a = 0;
    for (const cl::Buffer* b :
         std::initializer_list<const cl::Buffer*>{&params, &cases, &sums, &vbase, &idx})
      triangles_.setArg(a++, *b);
    fixed(triangles_, blocks, group, "kernel mc_triangles", &ev[3]);

    // Read back (in-order queue: the last read waits for everything).
    q.enqueueReadBuffer(pos, CL_FALSE, 0, mesh.positions.size() * 4, mesh.positions.data());
    q.enqueueReadBuffer(nrm, CL_FALSE, 0, mesh.normals.size() * 4, mesh.normals.data());
    q.enqueueReadBuffer(idx, CL_TRUE, 0, mesh.indices.size() * 4, mesh.indices.data());
    times_.vertices = ms(ev[2]);
    times_.triangles = ms(ev[3]);
    return mesh;
  });
}

}  // namespace voxfuse
