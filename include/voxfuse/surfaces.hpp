// Surfaces of materials: marching cubes of each probability volume at an iso-value (the
// first paper's section 4.2, iso 0.5), on the device with a scalar reference, and mesh
// measures (area, enclosed volume, manifold checks) for tests and reports.
#pragma once

#include <memory>
#include <vector>

#include "voxfuse/device.hpp"
#include "voxfuse/mesh.hpp"
#include "voxfuse/volume.hpp"

namespace voxfuse {

struct SurfaceOptions {
  float iso = 0.5f;  ///< inside: value >= iso
};

/// Marching cubes on the device: cell classification (kernels/mc_cells.cl), a prefix-sum
/// compaction (kernels/mc_scan.cl) and vertex and triangle output (kernels/mc_triangles.cl).
/// The mesh is indexed (one vertex per crossed grid edge), closed (the volume is padded with
/// a value below iso), wound counter-clockwise seen from outside in world space (mirroring
/// affines included), with normals from the value's gradient pointing out of the material.
/// Its vertex and triangle order is deterministic and equal to marching_cubes_reference's.
class MarchingCubes {
 public:
  explicit MarchingCubes(std::shared_ptr<Device> device);
  /// values: grid.voxels() floats, x fastest.
  Mesh extract(const Grid& grid, const std::vector<float>& values,
               const SurfaceOptions& options = {});
  /// The same from a device buffer of grid.voxels() floats (e.g. a classification's output).
  Mesh extract(const Grid& grid, const cl::Buffer& values, const SurfaceOptions& options = {});

  /// Device time (ms, from profiling events) of each step of the last extract().
  struct StepTimes {
    double cells = 0, scan = 0, vertices = 0, triangles = 0;  ///< scan: block sums + scan
    ///< (cells: inside bits + cases)
  };
  const StepTimes& last_step_times() const { return times_; }

 private:
  StepTimes times_;
  std::shared_ptr<Device> device_;
  cl::Kernel inside_, cells_, block_sums_, scan_, vertices_, triangles_;
};

/// The scalar C++ reference of the device pipeline: the same shared functions, serially.
Mesh marching_cubes_reference(const Grid& grid, const std::vector<float>& values,
                              const SurfaceOptions& options = {});

/// Measures of a mesh.
struct MeshStats {
  size_t vertices = 0, triangles = 0;
  double area = 0;               ///< mm^2
  double volume = 0;             ///< signed enclosed volume, mm^3: positive when wound outward
  size_t boundary_edges = 0;     ///< edges used by one triangle
  size_t nonmanifold_edges = 0;  ///< edges used by more than two
  size_t misoriented_edges = 0;  ///< edges used twice in the same direction
  /// Closed, two-manifold and consistently oriented.
  bool closed_manifold() const {
    return boundary_edges == 0 && nonmanifold_edges == 0 && misoriented_edges == 0;
  }
};
MeshStats mesh_stats(const Mesh& mesh);

}  // namespace voxfuse
