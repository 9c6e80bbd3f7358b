// voxfuse._voxfuse.surfaces: marching cubes of each volume on the device (optionally
// simplified), as meshes whose vertex, normal and face arrays are views of the library's.
#include "voxfuse/surfaces.hpp"

#include "bindings.hpp"
#include "core/limits.hpp"
#include "voxfuse/errors.hpp"
#include "voxfuse/mesh.hpp"
#include "voxfuse/study.hpp"

namespace voxfuse::py_bind {
namespace {

struct PyMesh {
  Mesh mesh;
  SimplifyReport simplified;
};

py::object mesh_array(py::object self, int which) {
  const Mesh& m = self.cast<PyMesh&>().mesh;
  if (which == 2) {
    const py::ssize_t s = sizeof(uint32_t);
    return view(py::dtype::of<uint32_t>(), {py::ssize_t(m.triangle_count()), 3}, {3 * s, s},
                m.indices.data(), self);
  }
  const std::vector<float>& v = which == 0 ? m.positions : m.normals;
  if (which == 1 && v.empty()) return py::none();
  const py::ssize_t s = sizeof(float);
  return view(py::dtype::of<float>(), {py::ssize_t(m.vertex_count()), 3}, {3 * s, s}, v.data(),
              self);
}

std::vector<std::shared_ptr<PyMesh>> extract(const std::vector<std::shared_ptr<PyVolume>>& volumes,
                                             double iso, double simplify_mm,
                                             const std::string& frame, const py::object& device,
                                             const py::object& progress) {
  limits::require("iso", iso, limits::kSurfaceIso);
  limits::require("simplify", simplify_mm, limits::kSimplify);
  if (frame != "world" && frame != "scaled")
    throw Error("frame: \"" + frame + "\" (world or scaled)");
  if (volumes.empty()) throw Error("surfaces: no volumes given");
  std::vector<std::shared_ptr<PyMesh>> out;
  auto dev = device_of(device);
  Released(dev).run(
      [&](const Tick& tick) {
        MarchingCubes mc(dev->device);
        SurfaceOptions options;
        options.iso = static_cast<float>(iso);
        for (size_t k = 0; k < volumes.size(); ++k) {
          const Volume& v = volumes[k]->volume;
          // Every mesh on one grid, so that they overlay each other and the volumes.
          if (k > 0) check_aligned(volumes[0]->volume, v, 1e-3);
          Grid grid = v.grid;
          if (frame == "scaled") grid.affine = affine_from_spacing(grid.spacing);
          auto m = std::make_shared<PyMesh>();
          m->mesh = mc.extract(grid, v.to_float(), options);
          if (simplify_mm > 0) m->mesh = simplify(m->mesh, simplify_mm, &m->simplified);
          out.push_back(m);
          tick(static_cast<long long>(k + 1), static_cast<double>(volumes.size()));
        }
      },
      progress);
  return out;
}

}  // namespace

void bind_surfaces(py::module_& m) {
  py::class_<PyMesh, std::shared_ptr<PyMesh>>(m, "Mesh")
      .def_property_readonly("vertices", [](py::object self) { return mesh_array(self, 0); })
      .def_property_readonly("normals", [](py::object self) { return mesh_array(self, 1); })
      .def_property_readonly("faces", [](py::object self) { return mesh_array(self, 2); })
      .def_property_readonly("stats",
                             [](const PyMesh& p) {
                               const MeshStats s = mesh_stats(p.mesh);
                               py::dict out;
                               out["vertices"] = s.vertices;
                               out["triangles"] = s.triangles;
                               out["area_mm2"] = s.area;
                               out["volume_mm3"] = s.volume;
                               out["closed_manifold"] = s.closed_manifold();
                               out["simplified_from"] = p.simplified.triangles_before;
                               out["max_distance_mm"] = p.simplified.max_distance();
                               return out;
                             })
      .def("write_ply", [](const PyMesh& p, const std::string& path) {
        py::gil_scoped_release nogil;
        write_ply(path, p.mesh);
      });
  m.def("surfaces", &extract, py::arg("volumes"), py::arg("iso"), py::arg("simplify"),
        py::arg("frame"), py::arg("device"), py::arg("progress"));
}

}  // namespace voxfuse::py_bind
