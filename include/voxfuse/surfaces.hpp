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

/// Marching cubes on the device, flying-edges style, one work item per x-row
/// (kernels/flying_edges.cl): inside bits of every sample row, each cell row's vertex and
/// triangle counts, a prefix sum over rows (kernels/mc_scan.cl), then each row's vertices and
/// triangles written once at its offsets. The mesh is indexed (one vertex per crossed grid
/// edge), closed (the volume is padded with a value below iso), wound counter-clockwise seen
/// from outside in world space (mirroring affines included), with normals from the value's
/// gradient pointing out of the material. Its vertex and triangle order is deterministic and
/// equal to marching_cubes_reference's: rows in (y, z) order; within a row its x-edge, then
/// y-edge, then z-edge vertices in x order, and its cells' triangles in x and table order.
class MarchingCubes {
 public:
  explicit MarchingCubes(std::shared_ptr<Device> device);
  /// values: grid.voxels() floats, x fastest, used in place (CL_MEM_USE_HOST_PTR). Non-finite
  /// values count as outside (a warning counts them): the extraction reruns on a copy with
  /// them just below iso and the finite minimum, so no vertex or normal is NaN.
  Mesh extract(const Grid& grid, const std::vector<float>& values,
               const SurfaceOptions& options = {});
  /// The same from a device buffer of grid.voxels() floats (e.g. a classification's output),
  /// taken as it is (finite values expected).
  Mesh extract(const Grid& grid, const cl::Buffer& values, const SurfaceOptions& options = {});

  /// Device time (ms, from profiling events) of each step of the last extract().
  struct StepTimes {
    double bits = 0, counts = 0, scan = 0, emit = 0;  ///< the kernels fe_bits .. fe_emit
    double read = 0;                                  ///< host wall time reading the mesh back
  };
  const StepTimes& last_step_times() const { return times_; }

 private:
  /// The pipeline; with nonfinite given, stops early (empty mesh, *nonfinite = true) when
  /// the volume holds a NaN or inf.
  Mesh run(const Grid& grid, const cl::Buffer& values, const SurfaceOptions& options,
           bool* nonfinite);
  StepTimes times_;
  std::shared_ptr<Device> device_;
  cl::Kernel bits_, counts_, scan_, emit_;
};

/// The scalar C++ reference of the device pipeline: the same shared functions, serially.
Mesh marching_cubes_reference(const Grid& grid, const std::vector<float>& values,
                              const SurfaceOptions& options = {});

/// Classic cell-by-cell marching cubes (host/surfaces/mc_classic.cpp), serially: the same
/// triangles and vertex positions as marching_cubes_reference, in cell order (each cell's
/// owned x-, y-, z-edge vertices, then all triangles cell by cell). A check of the
/// flying-edges pipeline that finds the same surface another way.
Mesh marching_cubes_classic(const Grid& grid, const std::vector<float>& values,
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
