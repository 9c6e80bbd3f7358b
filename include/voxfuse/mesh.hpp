// Indexed triangle meshes and their files: binary PLY, OBJ with an MTL of material colours
// and opacities, and glTF 2.0 binary (.glb). Writes are atomic (write_atomically).
#pragma once

#include <array>
#include <cstdint>
#include <string>
#include <vector>

namespace voxfuse {

/// An indexed triangle mesh in world coordinates (mm).
struct Mesh {
  std::vector<float> positions;   ///< 3 per vertex
  std::vector<float> normals;     ///< 3 per vertex (unit, out of the material) or empty
  std::vector<uint32_t> indices;  ///< 3 per triangle, counter-clockwise seen from outside

  size_t vertex_count() const { return positions.size() / 3; }
  size_t triangle_count() const { return indices.size() / 3; }
  bool empty() const { return indices.empty(); }
};

/// How a material's surface looks in the files that carry appearance (MTL, glTF).
struct MeshMaterial {
  std::string name;
  std::array<float, 3> colour = {0.8f, 0.8f, 0.8f};  ///< linear RGB in [0, 1]
  float opacity = 1.0f;                              ///< 1 opaque, 0 invisible
};

/// Binary little-endian PLY: float x y z (and nx ny nz when present), faces as uchar count +
/// uint indices. A comment line "SPACE=RAS" says the coordinates are world (RAS) millimetres,
/// which 3D Slicer honours (it assumes LPS otherwise); OBJ carries the same line.
void write_ply(const std::string& path, const Mesh& mesh);
/// Reads the PLY subset write_ply produces (binary little-endian, float vertex properties,
/// triangle faces); throws Error "PATH: problem" on anything else.
Mesh read_ply(const std::string& path);

/// One OBJ holding every mesh as a group using its material, and beside it (same stem,
/// .mtl) the materials with Kd = colour and d = opacity. meshes and materials pair up.
void write_obj(const std::string& path, const std::vector<Mesh>& meshes,
               const std::vector<MeshMaterial>& materials);

/// glTF 2.0 binary: one node and mesh per material, PBR base colour = colour and opacity,
/// alpha mode BLEND where opacity < 1. meshes and materials pair up.
void write_glb(const std::string& path, const std::vector<Mesh>& meshes,
               const std::vector<MeshMaterial>& materials);

}  // namespace voxfuse
