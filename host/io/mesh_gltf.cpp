// glTF 2.0 binary (.glb): one node, mesh and material per surface, positions and normals as
// float VEC3 and indices as uint, in one binary chunk. Coordinates stay in the volume's world
// millimetres (glTF's metres and +Y up are not applied: the meshes overlay the volume's frame).
#include <algorithm>
#include <cstdio>
#include <cstring>
#include <limits>
#include <nlohmann/json.hpp>

#include "io_util.hpp"
#include "voxfuse/errors.hpp"
#include "voxfuse/io.hpp"
#include "voxfuse/mesh.hpp"

namespace voxfuse {
namespace {

// Appends raw little-endian bytes to the binary chunk, 4-byte aligned.
size_t append(std::string& bin, const void* data, size_t bytes) {
  const size_t at = bin.size();
  bin.append(static_cast<const char*>(data), bytes);
  if (io_detail::host_is_big_endian())
    io_detail::swap_bytes(reinterpret_cast<uint8_t*>(&bin[at]), bytes / 4, 4);
  while (bin.size() % 4) bin.push_back('\0');
  return at;
}

void put_u32(std::string& out, uint32_t v) {
  for (int i = 0; i < 4; ++i) out.push_back(static_cast<char>((v >> (8 * i)) & 0xff));
}

}  // namespace

void write_glb(const std::string& path, const std::vector<Mesh>& meshes,
               const std::vector<MeshMaterial>& materials) {
  using nlohmann::json;
  if (meshes.size() != materials.size())
    throw Error(path + ": " + std::to_string(meshes.size()) + " meshes for " +
                std::to_string(materials.size()) + " materials");
  json doc = {{"asset", {{"version", "2.0"}, {"generator", "voxfuse"}}}, {"scene", 0}};
  json nodes = json::array(), gmeshes = json::array(), mats = json::array(), views = json::array(),
       accessors = json::array();
  std::string bin;
  // A buffer view + accessor for one array; returns the accessor's index.
  auto add = [&](const void* data, size_t count, bool vec3, bool indices) {
    const size_t bytes = count * (vec3 ? 12 : 4);
    const size_t at = append(bin, data, bytes);
    views.push_back({{"buffer", 0},
                     {"byteOffset", at},
                     {"byteLength", bytes},
                     {"target", indices ? 34963 : 34962}});
    json acc = {{"bufferView", views.size() - 1},
                {"componentType", indices ? 5125 : 5126},
                {"count", count},
                {"type", vec3 ? "VEC3" : "SCALAR"}};
    accessors.push_back(acc);
    return accessors.size() - 1;
  };
  // One node per non-empty mesh (glTF forbids primitives without data).
  for (size_t k = 0; k < meshes.size(); ++k) {
    const Mesh& m = meshes[k];
    if (m.empty()) continue;
    const auto& mat = materials[k];
    mats.push_back(
        {{"name", mat.name},
         {"pbrMetallicRoughness",
          {{"baseColorFactor", {mat.colour[0], mat.colour[1], mat.colour[2], mat.opacity}},
           {"metallicFactor", 0.0},
           {"roughnessFactor", 0.6}}},
         {"alphaMode", mat.opacity < 1 ? "BLEND" : "OPAQUE"},
         {"doubleSided", mat.opacity < 1}});
    const size_t pos = add(m.positions.data(), m.vertex_count(), true, false);
    // POSITION needs its bounds.
    std::array<float, 3> lo, hi;
    lo.fill(std::numeric_limits<float>::max());
    hi.fill(std::numeric_limits<float>::lowest());
    for (size_t v = 0; v < m.vertex_count(); ++v)
      for (int a = 0; a < 3; ++a) {
        lo[a] = std::min(lo[a], m.positions[3 * v + a]);
        hi[a] = std::max(hi[a], m.positions[3 * v + a]);
      }
    accessors[pos]["min"] = lo;
    accessors[pos]["max"] = hi;
    json attrs = {{"POSITION", pos}};
    if (!m.normals.empty()) attrs["NORMAL"] = add(m.normals.data(), m.vertex_count(), true, false);
    const size_t idx = add(m.indices.data(), m.indices.size(), false, true);
    gmeshes.push_back(
        {{"name", mat.name},
         {"primitives",
          {{{"attributes", attrs}, {"indices", idx}, {"material", mats.size() - 1}}}}});
    nodes.push_back({{"name", mat.name}, {"mesh", gmeshes.size() - 1}});
  }
  json scene_nodes = json::array();
  for (size_t i = 0; i < nodes.size(); ++i) scene_nodes.push_back(i);
  // (A scene's node list may not be empty: a file of empty meshes holds an empty scene.)
  doc["scenes"] =
      json::array({scene_nodes.empty() ? json::object() : json{{"nodes", scene_nodes}}});
  if (!nodes.empty()) doc["nodes"] = nodes;
  if (!gmeshes.empty()) {
    doc["meshes"] = gmeshes;
    doc["materials"] = mats;
    doc["accessors"] = accessors;
    doc["bufferViews"] = views;
    doc["buffers"] = {{{"byteLength", bin.size()}}};
  }
  // Container: 12-byte header, JSON chunk (space padded), BIN chunk (zero padded).
  std::string text = doc.dump();
  while (text.size() % 4) text.push_back(' ');
  std::string out;
  put_u32(out, 0x46546C67);  // "glTF"
  put_u32(out, 2);
  put_u32(out, static_cast<uint32_t>(12 + 8 + text.size() + (bin.empty() ? 0 : 8 + bin.size())));
  put_u32(out, static_cast<uint32_t>(text.size()));
  put_u32(out, 0x4E4F534A);  // "JSON"
  out += text;
  if (!bin.empty()) {
    put_u32(out, static_cast<uint32_t>(bin.size()));
    put_u32(out, 0x004E4942);  // "BIN\0"
    out += bin;
  }
  write_atomically(path, [&](const std::string& tmp) {
    FILE* f = std::fopen(tmp.c_str(), "wb");
    if (!f) throw Error(path + ": cannot open for writing");
    const bool ok = std::fwrite(out.data(), 1, out.size(), f) == out.size();
    if (std::fclose(f) != 0 || !ok) throw Error(path + ": write failed");
  });
}

}  // namespace voxfuse
