// Surfaces of materials: marching cubes of each probability volume at an iso-value (the
// first paper's section 4.2, iso 0.5), on the device with a scalar reference, and mesh
// measures (area, enclosed volume, manifold checks) for tests and reports.
#pragma once

#include <algorithm>
#include <array>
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

/// What simplify() did: triangle counts and how far the surfaces moved (mm). The distances
/// are sampled at vertices: the largest distance from a vertex of one mesh to the nearest
/// triangle of the other (exact point-triangle distance), in each direction.
struct SimplifyReport {
  size_t triangles_before = 0, triangles_after = 0;
  double original_to_simplified = 0;  ///< max over original vertices, mm
  double simplified_to_original = 0;  ///< max over points across the simplified triangles, mm
  double max_distance() const { return std::max(original_to_simplified, simplified_to_original); }
};

/// Edge-collapse simplification (meshoptimizer's meshopt_simplify) to a target geometric
/// error in mm, relative to the mesh's extent as meshoptimizer measures it; border vertices
/// stay locked (the marching-cubes meshes are closed and have none). Unused vertices are
/// dropped, normals kept. target_error_mm <= 0 returns the mesh unchanged. report, when
/// given, gets the counts and the distances both ways (original vertices to the simplified
/// surface; points spread over the simplified triangles to the original surface).
Mesh simplify(const Mesh& mesh, double target_error_mm, SimplifyReport* report = nullptr);

/// The largest distance (mm) from a vertex of `from` to the nearest triangle of `to`, by a
/// uniform grid of `to`'s triangle bounding boxes; 0 when `from` has no vertices, infinity
/// when `to` has no triangles but `from` has vertices.
double max_vertex_distance(const Mesh& from, const Mesh& to);
/// Exact distance from point p to triangle (a, b, c).
double point_triangle_distance(const std::array<double, 3>& p, const std::array<double, 3>& a,
                               const std::array<double, 3>& b, const std::array<double, 3>& c);

}  // namespace voxfuse
