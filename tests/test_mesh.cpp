// Mesh files (host/io/mesh.cpp, mesh_gltf.cpp): PLY round trip, OBJ + MTL read back by a
// tiny independent parser, glTF binary container and JSON, and errors on bad files.
#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <map>
#include <nlohmann/json.hpp>
#include <sstream>

#include "test_util.hpp"
#include "voxfuse/errors.hpp"
#include "voxfuse/mesh.hpp"
#include "voxfuse/phantom.hpp"
#include "voxfuse/surfaces.hpp"

using namespace voxfuse;

namespace {

// OBJ stores positions with 7 significant digits.
constexpr test::Tolerance kObjTol{1e-5, 1e-6};

Mesh torus() {
  Grid g;
  g.dims = {24, 24, 12};
  g.affine = {0.5, 0, 0, -6, 0, 0.5, 0, -6, 0, 0, 0.5, -3, 0, 0, 0, 1};
  return marching_cubes_reference(g, implicit_fractions(g, torus_distance({0, 0, 0}, 3.5, 1.5)));
}

std::string slurp(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  std::ostringstream s;
  s << in.rdbuf();
  return s.str();
}

// The OBJ subset write_obj emits, parsed independently: groups by usemtl, 1-based faces.
struct Obj {
  std::vector<float> v, vn;
  std::map<std::string, std::vector<uint32_t>> faces;  // per material, 0-based global
  std::string mtllib;
};
Obj parse_obj(const std::string& path) {
  Obj o;
  std::istringstream in(slurp(path));
  std::string line, tag, mat;
  while (std::getline(in, line)) {
    std::istringstream s(line);
    s >> tag;
    if (tag == "v" || tag == "vn") {
      float x, y, z;
      s >> x >> y >> z;
      auto& dst = tag == "v" ? o.v : o.vn;
      dst.insert(dst.end(), {x, y, z});
    } else if (tag == "usemtl") {
      s >> mat;
    } else if (tag == "mtllib") {
      s >> o.mtllib;
    } else if (tag == "f") {
      std::string w;
      while (s >> w) o.faces[mat].push_back(std::stoul(w.substr(0, w.find('/'))) - 1);
    }
  }
  return o;
}

}  // namespace

TEST(MeshFiles, PlyRoundTripIsExact) {
  const Mesh m = torus();
  ASSERT_GT(m.triangle_count(), 100u);
  const std::string path = test::scratch_dir() + "/torus.ply";
  write_ply(path, m);
  const Mesh r = read_ply(path);
  EXPECT_EQ(r.positions, m.positions);
  EXPECT_EQ(r.normals, m.normals);
  EXPECT_EQ(r.indices, m.indices);
  // The header is plain text a viewer can check: counts and the coordinate convention.
  const std::string text = slurp(path).substr(0, 400);
  EXPECT_NE(text.find("format binary_little_endian 1.0"), std::string::npos);
  EXPECT_NE(text.find("element face " + std::to_string(m.triangle_count())), std::string::npos);
  EXPECT_NE(text.find("SPACE=RAS"), std::string::npos);
}

TEST(MeshFiles, EmptyMeshRoundTrips) {
  const std::string path = test::scratch_dir() + "/empty.ply";
  write_ply(path, Mesh{});
  EXPECT_TRUE(read_ply(path).empty());
}

TEST(MeshFiles, ObjAndMtlCarryGeometryColourAndOpacity) {
  const Mesh a = torus();
  Mesh b = a;
  for (auto& p : b.positions) p += 10.0f;
  const std::vector<MeshMaterial> mats = {{"cortex", {0.1f, 0.8f, 0.2f}, 0.3f},
                                          {"renal medulla", {0.15f, 0.3f, 1.0f}, 0.6f}};
  const std::string dir = test::scratch_dir();
  write_obj(dir + "/kidney.obj", {a, b}, mats);
  const Obj o = parse_obj(dir + "/kidney.obj");
  EXPECT_EQ(o.mtllib, "kidney.mtl");
  ASSERT_EQ(o.v.size(), a.positions.size() * 2);
  ASSERT_EQ(o.vn.size(), o.v.size());
  for (size_t i = 0; i < a.positions.size(); ++i) {
    ASSERT_TRUE(kObjTol.ok(o.v[i], a.positions[i])) << "vertex " << i / 3;
    ASSERT_TRUE(kObjTol.ok(o.v[a.positions.size() + i], b.positions[i])) << "vertex " << i / 3;
  }
  // Faces: the first group indexes the first mesh, the second is offset by its vertices.
  ASSERT_EQ(o.faces.at("cortex"), a.indices);
  const auto& second = o.faces.at("renal_medulla");  // spaces become underscores
  ASSERT_EQ(second.size(), b.indices.size());
  for (size_t i = 0; i < second.size(); ++i) ASSERT_EQ(second[i], b.indices[i] + a.vertex_count());
  // The MTL: Kd is the colour, d the opacity, per material.
  const std::string mtl = slurp(dir + "/kidney.mtl");
  EXPECT_NE(mtl.find("newmtl cortex\n"), std::string::npos);
  EXPECT_NE(mtl.find("Kd 0.1000 0.8000 0.2000\n"), std::string::npos);
  EXPECT_NE(mtl.find("d 0.3000\n"), std::string::npos);
  EXPECT_NE(mtl.find("newmtl renal_medulla\n"), std::string::npos);
  EXPECT_NE(mtl.find("d 0.6000\n"), std::string::npos);
}

TEST(MeshFiles, GlbHasValidContainerAndAccessors) {
  const Mesh m = torus();
  const std::string path = test::scratch_dir() + "/torus.glb";
  write_glb(path, {m, Mesh{}}, {{"torus", {1, 0.5f, 0}, 0.5f}, {"nothing", {1, 1, 1}, 1}});
  const std::string bytes = slurp(path);
  auto u32 = [&](size_t at) {
    uint32_t v = 0;
    for (int i = 0; i < 4; ++i) v |= uint32_t(uint8_t(bytes[at + i])) << (8 * i);
    return v;
  };
  ASSERT_GE(bytes.size(), 20u);
  EXPECT_EQ(bytes.substr(0, 4), "glTF");
  EXPECT_EQ(u32(4), 2u);
  EXPECT_EQ(u32(8), bytes.size());
  const uint32_t json_len = u32(12);
  EXPECT_EQ(u32(16), 0x4E4F534Au);
  const auto doc = nlohmann::json::parse(bytes.substr(20, json_len));
  ASSERT_EQ(doc["meshes"].size(), 1u);  // the empty mesh is left out
  const auto& prim = doc["meshes"][0]["primitives"][0];
  EXPECT_EQ(doc["accessors"][prim["attributes"]["POSITION"].get<int>()]["count"], m.vertex_count());
  EXPECT_EQ(doc["accessors"][prim["indices"].get<int>()]["count"], m.indices.size());
  EXPECT_EQ(doc["materials"][0]["alphaMode"], "BLEND");
  EXPECT_FLOAT_EQ(doc["materials"][0]["pbrMetallicRoughness"]["baseColorFactor"][3].get<float>(),
                  0.5f);
  const size_t bin_at = 20 + json_len;
  EXPECT_EQ(u32(bin_at), doc["buffers"][0]["byteLength"].get<uint32_t>());
  EXPECT_EQ(bin_at + 8 + u32(bin_at), bytes.size());
}

TEST(MeshFiles, BadFilesAndTargetsAreErrors) {
  const std::string dir = test::scratch_dir();
  std::ofstream(dir + "/ascii.ply") << "ply\nformat ascii 1.0\nelement vertex 0\nend_header\n";
  EXPECT_THROW(read_ply(dir + "/ascii.ply"), Error);
  std::ofstream(dir + "/junk.ply") << "not a mesh";
  EXPECT_THROW(read_ply(dir + "/junk.ply"), Error);
  EXPECT_THROW(read_ply(dir + "/missing.ply"), Error);
  // Truncated body: the header promises more than the file holds.
  write_ply(dir + "/t.ply", torus());
  const std::string full = slurp(dir + "/t.ply");
  std::ofstream(dir + "/cut.ply", std::ios::binary) << full.substr(0, full.size() / 2);
  EXPECT_THROW(read_ply(dir + "/cut.ply"), Error);
  // A mesh indexing beyond its vertices, a missing folder, mismatched materials.
  Mesh bad;
  bad.positions = {0, 0, 0};
  bad.indices = {0, 0, 1};
  EXPECT_THROW(write_ply(dir + "/bad.ply", bad), Error);
  EXPECT_THROW(write_ply(dir + "/no/such/folder.ply", torus()), Error);
  EXPECT_THROW(write_obj(dir + "/x.obj", {torus()}, {}), Error);
  EXPECT_FALSE(std::filesystem::exists(dir + "/bad.ply"));
}
