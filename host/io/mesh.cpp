// Mesh files: binary little-endian PLY (write and read back), and OBJ with an MTL beside it
// carrying each material's colour (Kd) and opacity (d). Every file appears atomically.
#include "voxfuse/mesh.hpp"

#include <cerrno>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <memory>
#include <sstream>

#include "io_util.hpp"
#include "voxfuse/errors.hpp"
#include "voxfuse/io.hpp"

namespace voxfuse {
namespace {

// Index and normal counts must agree with the positions before anything is written.
void check_mesh(const std::string& path, const Mesh& m) {
  if (m.positions.size() % 3 || m.indices.size() % 3)
    throw Error(path + ": mesh arrays are not multiples of 3");
  if (!m.normals.empty() && m.normals.size() != m.positions.size())
    throw Error(path + ": mesh has " + std::to_string(m.normals.size() / 3) + " normals for " +
                std::to_string(m.vertex_count()) + " vertices");
  for (uint32_t i : m.indices)
    if (i >= m.vertex_count())
      throw Error(path + ": triangle index " + std::to_string(i) + " beyond the " +
                  std::to_string(m.vertex_count()) + " vertices");
}

// Values as little-endian bytes (the PLY body), swapped on a big-endian host.
template <class T>
void put_le(std::string& out, const T* v, size_t n) {
  const size_t at = out.size();
  out.resize(at + n * sizeof(T));
  std::memcpy(&out[at], v, n * sizeof(T));
  if (io_detail::host_is_big_endian())
    io_detail::swap_bytes(reinterpret_cast<uint8_t*>(&out[at]), n, sizeof(T));
}

// A material name usable as an OBJ group and MTL entry: no spaces or control characters.
std::string token(const std::string& name) {
  std::string s = name.empty() ? "material" : name;
  for (char& c : s)
    if (c <= ' ' || c == '#') c = '_';
  return s;
}

using File = std::unique_ptr<FILE, int (*)(FILE*)>;
File open_out(const std::string& path, const std::string& target) {
  FILE* f = std::fopen(path.c_str(), "wb");
  if (!f) throw Error(target + ": cannot open for writing: " + std::strerror(errno));
  return File(f, &std::fclose);
}
void close_checked(File& f, const std::string& target) {
  if (std::ferror(f.get()) || std::fclose(f.release()) != 0)
    throw Error(target + ": write failed: " + std::strerror(errno));
}

}  // namespace

void write_ply(const std::string& path, const Mesh& mesh) {
  check_mesh(path, mesh);
  const bool normals = !mesh.normals.empty();
  std::ostringstream h;
  h << "ply\nformat binary_little_endian 1.0\n"
    << "comment voxfuse surface: world coordinates in mm (the NIfTI RAS frame)\n"
    << "comment SPACE=RAS\n"  // 3D Slicer reads this line and skips its LPS assumption
    << "element vertex " << mesh.vertex_count() << "\n"
    << "property float x\nproperty float y\nproperty float z\n";
  if (normals) h << "property float nx\nproperty float ny\nproperty float nz\n";
  h << "element face " << mesh.triangle_count() << "\n"
    << "property list uchar uint vertex_indices\nend_header\n";
  // Body: interleaved vertices, then (3, i, j, k) per face.
  std::string body;
  for (size_t v = 0; v < mesh.vertex_count(); ++v) {
    put_le(body, &mesh.positions[3 * v], 3);
    if (normals) put_le(body, &mesh.normals[3 * v], 3);
  }
  for (size_t t = 0; t < mesh.triangle_count(); ++t) {
    body.push_back(3);
    put_le(body, &mesh.indices[3 * t], 3);
  }
  write_atomically(path, [&](const std::string& tmp) {
    File f = open_out(tmp, path);
    const std::string head = h.str();
    std::fwrite(head.data(), 1, head.size(), f.get());
    std::fwrite(body.data(), 1, body.size(), f.get());
    close_checked(f, path);
  });
}

Mesh read_ply(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw Error(path + ": cannot open");
  // Header: the subset write_ply produces (other layouts are refused by name).
  std::string line, word;
  std::getline(in, line);
  if (line != "ply") throw Error(path + ": not a PLY file");
  size_t nv = 0, nf = 0;
  std::vector<std::string> props;
  std::string element;
  while (std::getline(in, line) && line != "end_header") {
    std::istringstream s(line);
    s >> word;
    if (word == "format" && line.find("binary_little_endian") == std::string::npos)
      throw Error(path + ": only binary little-endian PLY is read (" + line + ")");
    if (word == "element") {
      size_t n = 0;
      s >> element >> n;
      if (element == "vertex")
        nv = n;
      else if (element == "face")
        nf = n;
      else
        throw Error(path + ": unsupported PLY element '" + element + "'");
    } else if (word == "property" && element == "vertex") {
      std::string type, name;
      s >> type >> name;
      if (type != "float") throw Error(path + ": vertex property " + name + " is not float");
      props.push_back(name);
    } else if (word == "property" && element == "face" &&
               line.find("list uchar") == std::string::npos)
      throw Error(path + ": faces must be 'list uchar uint' or 'list uchar int'");
  }
  if (line != "end_header") throw Error(path + ": PLY header has no end_header");
  const size_t np = props.size();
  if (np < 3 || props[0] != "x" || props[1] != "y" || props[2] != "z")
    throw Error(path + ": vertex properties must start with x y z");
  const bool normals = np >= 6 && props[3] == "nx" && props[4] == "ny" && props[5] == "nz";
  // Body: vertices, then triangles (count byte must be 3).
  Mesh m;
  std::vector<float> row(np);
  for (size_t v = 0; v < nv; ++v) {
    in.read(reinterpret_cast<char*>(row.data()), np * 4);
    m.positions.insert(m.positions.end(), row.begin(), row.begin() + 3);
    if (normals) m.normals.insert(m.normals.end(), row.begin() + 3, row.begin() + 6);
  }
  for (size_t f = 0; f < nf && in; ++f) {
    unsigned char count = 0;
    uint32_t tri[3];
    in.read(reinterpret_cast<char*>(&count), 1);
    if (count != 3) throw Error(path + ": face " + std::to_string(f) + " is not a triangle");
    in.read(reinterpret_cast<char*>(tri), sizeof tri);
    m.indices.insert(m.indices.end(), tri, tri + 3);
  }
  if (!in) throw Error(path + ": PLY body is truncated");
  if (io_detail::host_is_big_endian()) {
    io_detail::swap_bytes(reinterpret_cast<uint8_t*>(m.positions.data()), m.positions.size(), 4);
    io_detail::swap_bytes(reinterpret_cast<uint8_t*>(m.normals.data()), m.normals.size(), 4);
    io_detail::swap_bytes(reinterpret_cast<uint8_t*>(m.indices.data()), m.indices.size(), 4);
  }
  check_mesh(path, m);
  return m;
}

void write_obj(const std::string& path, const std::vector<Mesh>& meshes,
               const std::vector<MeshMaterial>& materials) {
  if (meshes.size() != materials.size())
    throw Error(path + ": " + std::to_string(meshes.size()) + " meshes for " +
                std::to_string(materials.size()) + " materials");
  for (const auto& m : meshes) check_mesh(path, m);
  const std::filesystem::path obj(path);
  const std::string mtl_name = obj.stem().string() + ".mtl";
  const std::string mtl_path = (obj.parent_path() / mtl_name).string();

  // The MTL: one entry per material; d is opacity (1 opaque), as Blender and MeshLab read it.
  write_atomically(mtl_path, [&](const std::string& tmp) {
    File f = open_out(tmp, mtl_path);
    std::fprintf(f.get(), "# voxfuse surface materials\n");
    for (const auto& mat : materials)
      std::fprintf(f.get(),
                   "\nnewmtl %s\nKa 0 0 0\nKd %.4f %.4f %.4f\nKs 0.2 0.2 0.2\nNs 32\n"
                   "d %.4f\nillum 2\n",
                   token(mat.name).c_str(), mat.colour[0], mat.colour[1], mat.colour[2],
                   mat.opacity);
    close_checked(f, mtl_path);
  });
  // The OBJ: a group per material; indices are 1-based and global across groups.
  write_atomically(path, [&](const std::string& tmp) {
    File f = open_out(tmp, path);
    FILE* o = f.get();
    std::fprintf(o,
                 "# voxfuse surfaces: world coordinates in mm (the NIfTI RAS frame)\n"
                 "# SPACE=RAS\nmtllib %s\n",
                 mtl_name.c_str());
    size_t base = 1;
    for (size_t k = 0; k < meshes.size(); ++k) {
      const Mesh& m = meshes[k];
      const bool n = !m.normals.empty();
      std::fprintf(o, "o %s\nusemtl %s\n", token(materials[k].name).c_str(),
                   token(materials[k].name).c_str());
      for (size_t v = 0; v < m.vertex_count(); ++v)
        std::fprintf(o, "v %.7g %.7g %.7g\n", m.positions[3 * v], m.positions[3 * v + 1],
                     m.positions[3 * v + 2]);
      for (size_t v = 0; n && v < m.vertex_count(); ++v)
        std::fprintf(o, "vn %.5g %.5g %.5g\n", m.normals[3 * v], m.normals[3 * v + 1],
                     m.normals[3 * v + 2]);
      for (size_t t = 0; t < m.triangle_count(); ++t) {
        const size_t a = m.indices[3 * t] + base, b = m.indices[3 * t + 1] + base,
                     c = m.indices[3 * t + 2] + base;
        if (n)
          std::fprintf(o, "f %zu//%zu %zu//%zu %zu//%zu\n", a, a, b, b, c, c);
        else
          std::fprintf(o, "f %zu %zu %zu\n", a, b, c);
      }
      base += m.vertex_count();
    }
    close_checked(f, path);
  });
}

}  // namespace voxfuse
