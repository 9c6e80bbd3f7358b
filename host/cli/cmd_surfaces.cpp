// `voxfuse surfaces DIR`: marching cubes of every material's probability volume in DIR
// (prob_<k>.nii.gz from the classification, else the phantom's fraction_<tissue>.nii.gz;
// on one grid, or each on its own grid in one world frame),
// written as binary PLY per material (the default), and on request (--formats) one OBJ + MTL
// and one glTF binary holding them all.
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <set>

#include "cli/commands.hpp"
#include "cli/option_checks.hpp"
#include "voxfuse/device.hpp"
#include "voxfuse/errors.hpp"
#include "voxfuse/grids.hpp"
#include "voxfuse/io.hpp"
#include "voxfuse/mesh.hpp"
#include "voxfuse/phantom.hpp"
#include "voxfuse/progress.hpp"
#include "voxfuse/study.hpp"
#include "voxfuse/surfaces.hpp"

namespace voxfuse::cli {
namespace {

namespace fs = std::filesystem;

struct Found {
  std::string name, path;
};

// Every probability volume of the folder (probability_files' order), named by its tissue.
std::vector<Found> find_materials(const std::string& dir) {
  std::vector<Found> found;
  for (const std::string& path : probability_files(dir)) found.push_back({tissue_of(path), path});
  return found;
}

// The paper's colours for the phantom's tissues (fat red, cortex green, medulla blue,
// collecting system white); class k of a classification takes the k-th of the same list.
std::array<float, 3> colour_of(const std::string& name, size_t index) {
  static const std::vector<std::array<float, 3>> kPalette = {
      {0.6f, 0.6f, 0.6f}, {0.9f, 0.15f, 0.1f}, {0.1f, 0.8f, 0.2f}, {0.15f, 0.3f, 1.0f},
      {1, 1, 1},          {0.9f, 0.7f, 0.1f},  {0.7f, 0.2f, 0.8f}, {0.1f, 0.8f, 0.8f}};
  for (int t = 0; t < kPhantomTissues; ++t)
    if (name == phantom_tissue_name(t)) return kPalette[t];
  const bool num =
      !name.empty() && std::all_of(name.begin(), name.end(), ::isdigit) && name.size() < 9;
  return kPalette[(num ? std::stoul(name) : index) % kPalette.size()];
}

}  // namespace

void add_surfaces(CLI::App& app, Globals& g) {
  auto* cmd = app.add_subcommand(
      "surfaces", "Iso-surfaces (marching cubes) of each material's probabilities, as meshes");
  struct Opts {
    std::string dir, out = "meshes", frame = "world";
    float iso = 0.5f, opacity = 0.5f;
    double simplify = 0;  ///< target error, mm; 0: no simplification
    std::vector<std::string> skip = {"background"}, formats = {"ply"};
  };
  auto o = std::make_shared<Opts>();
  cmd->add_option("dir", o->dir, "Folder with prob_<k>.nii.gz or fraction_<tissue>.nii.gz")
      ->required();
  cmd->add_option("--iso", o->iso, "Iso-value of the surfaces (a probability)")
      ->check(in(limits::kSurfaceIso))
      ->capture_default_str();
  cmd->add_option("-o,--out", o->out, "Output folder")->capture_default_str();
  cmd->add_option("--skip", o->skip, "Materials to leave out")
      ->delimiter(',')
      ->capture_default_str();
  // Binary PLY by default: compact (24 bytes a vertex, 13 a triangle, floats kept exactly)
  // and opened as it is by 3D Slicer, ParaView, MeshLab, Blender and VTK, one model per
  // material; OBJ is text three times the size, glTF for web viewers.
  cmd->add_option("--formats", o->formats,
                  "Mesh formats, any of ply (binary, one file per material), obj (one OBJ + "
                  "MTL), gltf or glb (one glTF 2.0 binary, .glb)")
      ->delimiter(',')
      ->check(CLI::IsMember({"ply", "obj", "gltf", "glb"}))
      ->capture_default_str();
  cmd->add_option("--opacity", o->opacity, "Opacity of every surface in the MTL and glTF")
      ->check(in(limits::kSurfaceOpacity))
      ->capture_default_str();
  cmd->add_option("--frame", o->frame,
                  "world: through the volume's affine (Slicer, FSLeyes); scaled: index x "
                  "spacing from voxel 0 (how ParaView places a NIfTI volume)")
      ->check(CLI::IsMember({"world", "scaled"}))
      ->capture_default_str();
  cmd->add_option("--simplify", o->simplify,
                  "Simplify each mesh to this target error (mm, meshoptimizer edge collapse); "
                  "0: keep the marching-cubes mesh")
      ->check(in(limits::kSimplify))
      ->capture_default_str();
  cmd->callback([o, &g] {
    // Check the inputs first, so a wrong folder fails before the device opens.
    std::vector<Found> found = find_materials(o->dir);
    const std::set<std::string> skip(o->skip.begin(), o->skip.end());
    found.erase(std::remove_if(found.begin(), found.end(),
                               [&](const Found& f) { return skip.count(f.name) > 0; }),
                found.end());
    if (found.empty()) throw Error(o->dir + ": every material is skipped (--skip)");
    std::error_code ec;
    fs::create_directories(o->out, ec);
    if (ec) throw Error(o->out + ": cannot create folder: " + ec.message());

    Progress progress("surfaces", static_cast<int>(found.size()) + 2, g.quiet);
    progress.step("opening the OpenCL device");
    MarchingCubes mc(Device::open(g.device));
    SurfaceOptions options;
    options.iso = o->iso;
    std::vector<Mesh> meshes;
    std::vector<SimplifyReport> reports;
    std::vector<MeshMaterial> materials;
    std::optional<Volume> first;
    for (const auto& f : found) {
      progress.step("extracting " + f.name);
      Volume v = read_volume(f.path);
      // The meshes must overlay each other and the volumes: on one grid, or on their own
      // grids in one world frame, each extracted on its own grid in world millimetres (the
      // scaled frame has no world: it needs one grid).
      if (first && !(grid_difference(first->grid, v.grid) <= 1e-3)) {
        if (o->frame == "scaled")
          throw Error(f.path + ": on another grid than " + first->source +
                      ": the scaled frame needs one grid (--frame world)");
        check_same_world(*first, "", v, "", false);
      }
      Grid grid = v.grid;
      if (o->frame == "scaled") grid.affine = affine_from_spacing(grid.spacing);
      meshes.push_back(mc.extract(grid, v.to_float(), options));
      if (o->simplify > 0) {
        reports.emplace_back();
        meshes.back() = simplify(meshes.back(), o->simplify, &reports.back());
      }
      materials.push_back({f.name, colour_of(f.name, materials.size()), o->opacity});
      if (!first) {
        v.bytes.clear();
        first = std::move(v);
      }
    }
    progress.step("writing meshes to " + o->out);
    auto has = [&](const char* f) {
      return std::find(o->formats.begin(), o->formats.end(), f) != o->formats.end();
    };
    for (size_t k = 0; k < meshes.size() && has("ply"); ++k)
      write_ply((fs::path(o->out) / (materials[k].name + ".ply")).string(), meshes[k]);
    if (has("obj")) write_obj((fs::path(o->out) / "surfaces.obj").string(), meshes, materials);
    if (has("glb") || has("gltf"))
      write_glb((fs::path(o->out) / "surfaces.glb").string(), meshes, materials);
    progress.done();

    // The report: one line per material.
    std::printf("voxfuse surfaces: iso %g, %s frame, meshes in %s/\n", o->iso, o->frame.c_str(),
                o->out.c_str());
    std::printf("  %-12s %10s %10s %12s %12s %s\n", "material", "vertices", "triangles",
                "area mm^2", "volume mL", "closed");
    for (size_t k = 0; k < meshes.size(); ++k) {
      const MeshStats s = mesh_stats(meshes[k]);
      std::printf("  %-12s %10zu %10zu %12.1f %12.3f %s\n", materials[k].name.c_str(), s.vertices,
                  s.triangles, s.area, s.volume / 1000.0, s.closed_manifold() ? "yes" : "no");
    }
    if (o->simplify > 0) {
      // Distances sampled at vertices, to the nearest triangle of the other mesh.
      std::printf("simplified to a target error of %g mm:\n", o->simplify);
      std::printf("  %-12s %10s %10s %14s %14s\n", "material", "tri before", "tri after",
                  "orig->simp mm", "simp->orig mm");
      for (size_t k = 0; k < reports.size(); ++k)
        std::printf("  %-12s %10zu %10zu %14.4f %14.4f\n", materials[k].name.c_str(),
                    reports[k].triangles_before, reports[k].triangles_after,
                    reports[k].original_to_simplified, reports[k].simplified_to_original);
    }
  });
}

}  // namespace voxfuse::cli
