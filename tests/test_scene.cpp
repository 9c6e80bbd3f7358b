// Scene files: parsing, inheritance down scene -> cluster -> object, JSON-path errors, depth
// compositing of clusters, viewports, turntables and the command line.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <limits>

#include "test_util.hpp"
#include "voxfuse/errors.hpp"
#include "voxfuse/material.hpp"
#include "voxfuse/scene.hpp"
#include "voxfuse/study.hpp"

using namespace voxfuse;
namespace fs = std::filesystem;

namespace {

// A 20^3 grid of 1 mm voxels holding a solid ball (value 1, soft 1-voxel edge) at c, radius r.
Volume ball(std::array<double, 3> c, double r) {
  Grid g;
  g.dims = {20, 20, 20};
  g.spacing = {1, 1, 1};
  g.affine = affine_from_spacing(g.spacing);
  std::vector<float> v(g.voxels());
  for (int z = 0; z < 20; ++z)
    for (int y = 0; y < 20; ++y)
      for (int x = 0; x < 20; ++x) {
        const double d =
            std::sqrt((x - c[0]) * (x - c[0]) + (y - c[1]) * (y - c[1]) + (z - c[2]) * (z - c[2]));
        v[g.index(x, y, z)] = float(std::clamp(r + 0.5 - d, 0.0, 1.0));
      }
  return Volume::from_float(g, v);
}

// A scratch folder with a.nii.gz (ball near the viewer at azimuth 0), b.nii.gz (ball behind
// it, shifted right), probs/prob_bone.nii.gz + probs/prob_soft.nii.gz and red.json.
struct Files {
  std::string dir;
  Files() : dir(test::scratch_dir()) {
    write_nifti(dir + "/a.nii.gz", ball({8, 6, 10}, 4));
    write_nifti(dir + "/b.nii.gz", ball({12, 14, 10}, 4));
    fs::create_directories(dir + "/probs");
    write_nifti(dir + "/probs/prob_bone.nii.gz", ball({10, 10, 10}, 3));
    write_nifti(dir + "/probs/prob_soft.nii.gz", ball({10, 10, 10}, 6));
    std::ofstream(dir + "/red.json") << R"({"points": [[0, 1, 0, 0, 0], [0.5, 1, 0, 0, 1]]})";
  }
  Scene parse(const std::string& text) const { return parse_scene(text, "scene.json", dir); }
  // The one-line message parse throws, or "" when it parses.
  std::string error(const std::string& text) const {
    try {
      parse(text);
    } catch (const Error& e) {
      return e.what();
    }
    return "";
  }
};

const char* kFull = R"({
  "camera": {"azimuth": 40, "elevation": 20, "fov": 25},
  "lights": [{"direction": [0, 0, 1]}, {"direction": [1, 1, 1], "colour": [0.5, 0.5, 0.5]}],
  "preferences": {"step": 0.25, "early_termination": 0.95, "background": [0.1, 0.2, 0.3]},
  "shading": {"model": "phong", "ks": 0.5, "shininess": 40},
  "output": {"size": [64, 48], "file": "out.png"},
  "clusters": [
    {"name": "mr", "objects": [
        {"name": "t1", "file": "a.nii.gz", "tf": "red.json"},
        {"file": "b.nii.gz", "tf": {"points": [[0, 0, 1, 0, 0], [1, 0, 1, 0, 0.5]]}}],
     "fusion": {"method": "MF-MPP", "decision": "fixed", "weights": [0.25, 0.75]}},
    {"name": "tissues", "probabilities": "probs",
     "materials": {"bone": {"colour": [1, 1, 0.9], "opacity": 0.7}},
     "fusion": {"method": "composed"},
     "camera": {"azimuth": 10, "zoom": 2},
     "preferences": {"step": 1, "early_termination": false},
     "shading": {"model": "emission-absorption"},
     "viewport": [32, 0, 32, 24]}
  ]
})";

// Straight RGBA of pixel (x, y).
std::array<float, 4> px(const Image& im, int x, int y) {
  const float* p = &im.rgba[(size_t(y) * im.width + x) * 4];
  return {p[0], p[1], p[2], p[3]};
}

}  // namespace

TEST(Scene, ParsesAFullScene) {
  const Files f;
  const Scene s = f.parse(kFull);
  EXPECT_EQ(s.width, 64);
  EXPECT_EQ(s.height, 48);
  EXPECT_EQ(s.output, (fs::path(f.dir) / "out.png").string());
  ASSERT_EQ(s.clusters.size(), 2u);
  const SceneCluster& mr = s.clusters[0];
  EXPECT_EQ(mr.name, "mr");
  EXPECT_EQ(mr.fusion, Fusion::MF_MPP);
  EXPECT_EQ(mr.decision, Decision::Fixed);
  EXPECT_EQ(mr.weights, (std::vector<float>{0.25f, 0.75f}));
  ASSERT_EQ(mr.objects.size(), 2u);
  EXPECT_EQ(mr.objects[0].name, "t1");
  EXPECT_EQ(mr.objects[1].name, "b.nii.gz");
  ASSERT_TRUE(mr.objects[0].tf && mr.objects[1].tf);
  EXPECT_FLOAT_EQ(mr.objects[0].tf->eval(0.25f)[3], 0.5f);  // from red.json
  EXPECT_FLOAT_EQ(mr.objects[1].tf->eval(1)[1], 1);         // inline
  EXPECT_FALSE(mr.own_camera);
  EXPECT_FALSE(mr.viewport);
  const SceneCluster& t = s.clusters[1];
  EXPECT_EQ(t.fusion, Fusion::Composed);
  ASSERT_EQ(t.prob_files.size(), 2u);
  EXPECT_EQ(tissue_of(t.prob_files[0]), "bone");
  EXPECT_FLOAT_EQ(t.materials[0].opacity, 0.7f);
  EXPECT_FLOAT_EQ(t.materials[0].colour[2], 0.9f);
  EXPECT_FLOAT_EQ(t.materials[1].opacity, 0.2f);  // default for an unnamed tissue
  EXPECT_TRUE(t.own_camera);
  ASSERT_TRUE(t.viewport);
  EXPECT_EQ(t.viewport->x, 32);
  EXPECT_EQ(t.viewport->width, 32);
  EXPECT_EQ(t.viewport->height, 24);
  EXPECT_FALSE(t.view.shading.phong);
  EXPECT_GT(t.view.prefs.term_alpha, 1);  // early termination off
}

TEST(Scene, CameraLightsAndPreferencesInheritUnlessOverridden) {
  const Files f;
  const Scene s = f.parse(kFull);
  // Scene level reaches the objects of a cluster that sets nothing.
  for (const SceneObject& o : s.clusters[0].objects) {
    EXPECT_DOUBLE_EQ(o.view.camera.azimuth_deg, 40);
    EXPECT_DOUBLE_EQ(o.view.camera.elevation_deg, 20);
    EXPECT_DOUBLE_EQ(o.view.camera.fov_deg, 25);
    EXPECT_FLOAT_EQ(o.view.prefs.step_vox, 0.25f);
    EXPECT_FLOAT_EQ(o.view.prefs.term_alpha, 0.95f);
    ASSERT_EQ(o.view.lights.size(), 2u);
    EXPECT_FLOAT_EQ(o.view.lights[1].colour[0], 0.5f);
    EXPECT_FLOAT_EQ(o.view.shading.ks, 0.5f);
    EXPECT_TRUE(o.view.shading.phong);
  }
  // Overridden at cluster level field by field: azimuth and zoom replaced, the rest kept.
  const SceneView& v = s.clusters[1].view;
  EXPECT_DOUBLE_EQ(v.camera.azimuth_deg, 10);
  EXPECT_DOUBLE_EQ(v.camera.zoom, 2);
  EXPECT_DOUBLE_EQ(v.camera.elevation_deg, 20);
  EXPECT_DOUBLE_EQ(v.camera.fov_deg, 25);
  EXPECT_FLOAT_EQ(v.prefs.step_vox, 1);
  EXPECT_FLOAT_EQ(v.prefs.background[2], 0.3f);  // inherited
  EXPECT_EQ(v.lights.size(), 2u);
  EXPECT_FLOAT_EQ(v.shading.ks, 0.5f);  // model changed, coefficients inherited
  // The scene level itself keeps its own values.
  EXPECT_DOUBLE_EQ(s.view.camera.azimuth_deg, 40);
  EXPECT_FLOAT_EQ(s.view.prefs.background[3], 1);
}

TEST(Scene, ErrorsNameTheJsonPathOnOneLine) {
  const Files f;
  auto with = [](const std::string& cluster, const std::string& top = "") {
    return "{" + top + R"("clusters": [)" + cluster + "]}";
  };
  const std::string obj = R"("objects": [{"file": "a.nii.gz"}])";
  const std::vector<std::pair<std::string, std::string>> cases = {
      {with("{" + obj + R"(, "fusion": {"method": "PFX"}})"),
       "scene.json: clusters[0].fusion.method: unknown method \"PFX\" (expected composed,"},
      {with("{" + obj + R"(, "fusion": {"method": "PF-OPP"}})",
            R"("preferences": {"step": "fast"}, )"),
       "scene.json: preferences.step: expected a number, got a string"},
      {with("{" + obj + R"(, "fusion": {"method": 3}})"),
       "scene.json: clusters[0].fusion.method: expected a string, got a number"},
      {with(R"({"objects": {"file": "a.nii.gz"}, "fusion": {"method": "PF-OPP"}})"),
       "scene.json: clusters[0].objects: expected an array of objects, got an object"},
      {with(R"({"objects": [{"file": "nope.nii.gz"}], "fusion": {"method": "PF-OPP"}})"),
       "scene.json: clusters[0].objects[0].file: no such file \"nope.nii.gz\""},
      {with(R"({"probabilities": "nowhere", "fusion": {"method": "composed"}})"),
       "scene.json: clusters[0].probabilities: no such folder \"nowhere\""},
      {with(
           R"({"objects": [{"file": "a.nii.gz", "tf": "none.json"}], "fusion": {"method": "PF-OPP"}})"),
       "scene.json: clusters[0].objects[0].tf: no such file \"none.json\""},
      {with("{" + obj + R"(, "fusion": {"method": "PF-OPP", "mehtod": 1}})"),
       "scene.json: clusters[0].fusion.mehtod: unknown key (expected one of method, decision,"},
      {with("{" + obj + R"(, "fusion": {"method": "PF-OPP"}})", R"("camrea": {}, )"),
       "scene.json: camrea: unknown key (expected one of camera, lights,"},
      {with("{" + obj +
            R"(, "fusion": {"method": "PF-OPP"}, "camera": {"azimuth": 1, "roll": 2}})"),
       "scene.json: clusters[0].camera.roll: unknown key"},
      {with("{" + obj + R"(, "fusion": {"method": "composed"}})"),
       "scene.json: clusters[0].fusion.method: method composed needs \"probabilities\""},
      {with("{" + obj + R"(, "fusion": {"method": "PF-OPP", "decision": "vote"}})"),
       "scene.json: clusters[0].fusion.decision: unknown decision \"vote\""},
      {with(
           R"({"probabilities": "probs", "materials": {"skin": {"opacity": 1}}, "fusion": {"method": "composed"}})"),
       "scene.json: clusters[0].materials.skin: no probability file for tissue \"skin\" (have "
       "bone, soft)"},
      {with("{" + obj + R"(, "fusion": {"method": "PF-OPP"}, "viewport": [0, 0, 600, 10]})"),
       "scene.json: clusters[0].viewport: lies outside the 512x512 output image"},
      {with("{" + obj +
            R"(, "fusion": {"method": "PF-MPP", "decision": "fixed", "weights": [1, 2]}})"),
       "scene.json: clusters[0].fusion.weights: expected an array of 1 numbers, got 2"},
      {with("{" + obj +
            R"(, "fusion": {"method": "PF-OPP"}, "preferences": {"early_termination": 3}})"),
       "scene.json: clusters[0].preferences.early_termination: must lie in (0, 1], got 3"},
      {with("{" + obj + R"(, "fusion": {"method": "PF-OPP"}, "lights": [{"direction": [0, 1]}]})"),
       "scene.json: clusters[0].lights[0].direction: expected an array of 3 numbers, got 2"},
      {with("{" + obj + R"(, "fusion": {"method": "PF-OPP"}})").substr(1),
       "scene.json: invalid JSON: "},
      {R"({"clusters": []})", "scene.json: clusters: expected a non-empty array of clusters"},
      {with("{" + obj + R"(, "fusion": {"method": "PF-OPP"}})",
            R"("preferences": {"depth_alpha": 2}, )"),
       "scene.json: preferences.depth_alpha: 2 is outside (0, 1]"},
      {with("{" + obj + "}"), "scene.json: clusters[0]: missing key \"fusion\""},
  };
  for (const auto& [text, want] : cases) {
    const std::string got = f.error(text);
    EXPECT_EQ(got.substr(0, want.size()), want) << "scene: " << text;
    EXPECT_EQ(got.find('\n'), std::string::npos) << got;
  }
  // The TF parser's own errors are prefixed with the path too.
  const std::string bad_tf = f.error(with(
      R"({"objects": [{"file": "a.nii.gz", "tf": {"points": [[0, 1]]}}], "fusion": {"method": "PF-OPP"}})"));
  EXPECT_EQ(bad_tf, "scene.json: clusters[0].objects[0].tf: points[0] must be [value, r, g, b, a]");
}

TEST(Scene, CompositeByDepthOrdersLayersBackToFront) {
  const float inf = std::numeric_limits<float>::infinity();
  auto layer = [](std::array<float, 4> c, float depth) {
    Image im;
    im.width = im.height = 1;
    im.rgba = {c[0], c[1], c[2], c[3]};
    im.depth = {depth};
    return im;
  };
  const Image near_red = layer({1, 0, 0, 0.5f}, 10), far_green = layer({0, 1, 0, 1}, 20),
              none = layer({0, 0, 0, 0}, inf);
  const std::array<float, 4> bg = {0, 0, 1, 1};
  for (const auto& order : {std::vector<const Image*>{&near_red, &far_green, &none},
                            std::vector<const Image*>{&none, &far_green, &near_red}}) {
    const Image c = composite_by_depth(order, bg);
    EXPECT_FLOAT_EQ(c.rgba[0], 0.5f);  // half red over opaque green, whatever the list order
    EXPECT_FLOAT_EQ(c.rgba[1], 0.5f);
    EXPECT_FLOAT_EQ(c.rgba[2], 0);
    EXPECT_FLOAT_EQ(c.rgba[3], 1);
    EXPECT_FLOAT_EQ(c.depth[0], 10);
  }
  const Image alone = composite_by_depth({&none}, bg);
  EXPECT_FLOAT_EQ(alone.rgba[2], 1);
  EXPECT_TRUE(std::isinf(alone.depth[0]));
}

// Ball a (near, left) and ball b (far, right) as two clusters, each opaque in its own colour.
std::string two_clusters(bool swap, const std::string& extra_b = "") {
  const std::string a = R"({"name": "a", "objects": [{"file": "a.nii.gz",
      "tf": {"points": [[0, 1, 0, 0, 0], [0.5, 1, 0, 0, 1]]}}], "fusion": {"method": "PF-OPP"}})";
  const std::string b = R"({"name": "b", "objects": [{"file": "b.nii.gz",
      "tf": {"points": [[0, 0, 1, 0, 0], [0.5, 0, 1, 0, 1]]}}], "fusion": {"method": "PF-OPP"})" +
                        extra_b + "}";
  return R"({"camera": {"azimuth": 0, "elevation": 0}, "shading": {"model": "emission-absorption"},
    "output": {"size": [40, 40]}, "preferences": {"background": [0, 0, 0, 1]},
    "clusters": [)" +
         (swap ? b + ", " + a : a + ", " + b) + "]}";
}

TEST(Scene, TwoClustersCompositeInDepthOrder) {
  const Files f;
  auto device = Device::open();
  const Image ab = SceneRenderer(device, f.parse(two_clusters(false))).render();
  const Image ba = SceneRenderer(device, f.parse(two_clusters(true))).render();
  ASSERT_EQ(ab.width, 40);
  ASSERT_EQ(ab.height, 40);
  // The order of the clusters in the file does not matter, but where neither layer passes the
  // depth threshold (+inf, faint edges) the tie keeps the file order: "over" differs slightly.
  size_t differ = 0;
  double worst = 0;
  for (size_t i = 0; i < ab.rgba.size(); ++i) {
    const double d = std::fabs(ab.rgba[i] - ba.rgba[i]);
    if (d > 0) ++differ;
    const size_t p = i / 4;
    if (std::isfinite(ab.depth[p])) {
      EXPECT_EQ(d, 0) << "pixel " << p << " has a depth";
    }
    worst = std::max(worst, d);
  }
  EXPECT_LT(worst, 0.25) << differ << " values differ";
  // Looking along +y: ball a (y = 6) is in front of ball b (y = 14); x grows to the right.
  bool red = false, green = false, red_over_overlap = false;
  for (int x = 0; x < 40; ++x) {
    const auto p = px(ab, x, 20);
    if (p[0] > 0.9f && p[1] < 0.1f) red = true;
    if (p[1] > 0.9f && p[0] < 0.1f) green = true;
  }
  // Where both balls cover a pixel (between their centres) the near one, red, wins.
  const auto mid = px(ab, 20, 20);
  red_over_overlap = mid[0] > 0.9f && mid[1] < 0.1f;
  EXPECT_TRUE(red);
  EXPECT_TRUE(green);
  EXPECT_TRUE(red_over_overlap) << "centre pixel " << mid[0] << "," << mid[1] << "," << mid[2];
  // Depth: the nearest first hit.
  EXPECT_LT(ab.depth[20 * 40 + 20], std::numeric_limits<float>::infinity());
}

// Clusters composited into the whole frame look through one camera: both frame the union of
// their occupied regions (each ball's bricks). A scene's fit parses as grid, occupied or a
// box, and bad ones are refused with their path.
TEST(Scene, ClustersSharingTheFrameFitTheUnionOfTheirRegions) {
  const Files f;
  auto device = Device::open();
  SceneRenderer r(device, f.parse(two_clusters(false)));
  const RenderSettings a = r.settings(0, {}), b = r.settings(1, {});
  ASSERT_EQ(a.camera.fit, CameraFit::Sphere);
  ASSERT_EQ(b.camera.fit, CameraFit::Sphere);
  EXPECT_EQ(a.camera.fit_sphere, b.camera.fit_sphere);
  // Both balls (1 mm voxels, identity affine: world = voxel) lie inside the shared sphere.
  const auto& u = a.camera.fit_sphere;
  for (const auto& [c, rad] :
       {std::pair<std::array<double, 3>, double>{{8, 6, 10}, 4.5}, {{12, 14, 10}, 4.5}})
    EXPECT_LE(std::hypot(c[0] - u[0], c[1] - u[1], c[2] - u[2]) + rad, u[3] + 1e-9);
  EXPECT_EQ(r.occupied_sphere(0), r.occupied_sphere(1));

  const std::string one = R"({"name": "a", "objects": [{"file": "a.nii.gz"}],
      "fusion": {"method": "PF-OPP"}})";
  auto with_camera = [&](const std::string& cam) {
    return R"({"camera": )" + cam + R"(, "clusters": [)" + one + "]}";
  };
  EXPECT_EQ(f.parse(with_camera(R"({"fit": "grid"})")).clusters[0].view.camera.fit,
            CameraFit::Grid);
  EXPECT_EQ(f.parse(with_camera("{}")).clusters[0].view.camera.fit, CameraFit::Occupied);
  const Camera sphere = f.parse(with_camera(R"({"fit": {"centre": [1, 2, 3], "radius": 9}})"))
                            .clusters[0]
                            .view.camera;
  EXPECT_EQ(sphere.fit, CameraFit::Sphere);
  EXPECT_EQ(sphere.fit_sphere, (std::array<double, 4>{1, 2, 3, 9}));
  EXPECT_NE(f.error(with_camera(R"({"fit": "tight"})")).find("scene.json: camera.fit: \"tight\""),
            std::string::npos);
  EXPECT_NE(f.error(with_camera(R"({"fit": {"centre": [1, 2, 3], "radius": 0}})"))
                .find("camera.fit.radius:"),
            std::string::npos);
  EXPECT_NE(f.error(with_camera(R"({"fit": {"centre": [1, 2, 3]}})"))
                .find("camera.fit: a sphere needs both centre and radius"),
            std::string::npos);
  EXPECT_NE(f.error(with_camera(R"({"fit": [1, 2, 3]})")).find("camera.fit: expected a string"),
            std::string::npos);
}

TEST(Scene, ClusterWithItsOwnCameraRendersIntoItsViewport) {
  const Files f;
  auto device = Device::open();
  const Scene s = f.parse(
      two_clusters(false, R"(, "camera": {"azimuth": 90, "zoom": 1.5}, "viewport": [0, 0, 16, 12],
               "preferences": {"background": [0, 0, 1, 1]})"));
  ASSERT_TRUE(s.clusters[1].own_camera);
  SceneRenderer r(device, s);
  const RenderSettings vs = r.settings(1, {});
  EXPECT_EQ(vs.width, 16);
  EXPECT_EQ(vs.height, 12);
  EXPECT_DOUBLE_EQ(vs.camera.azimuth_deg, 90);
  EXPECT_DOUBLE_EQ(r.settings(0, {}).camera.azimuth_deg, 0);
  const Image im = r.render();
  // The viewport's corner shows its cluster's blue background, the image outside the scene's
  // black; the ball b shows in the viewport's middle, green.
  const auto corner = px(im, 0, 0), outside = px(im, 39, 39), inside = px(im, 8, 6);
  EXPECT_FLOAT_EQ(corner[2], 1);
  EXPECT_FLOAT_EQ(outside[2], 0);
  EXPECT_GT(inside[1], 0.5f) << inside[0] << "," << inside[1] << "," << inside[2];
  // Ball a (red), outside the viewport, stays in the full-frame layer: some red remains.
  bool red = false;
  for (int y = 12; y < 40; ++y)
    for (int x = 0; x < 40; ++x) red = red || (px(im, x, y)[0] > 0.9f);
  EXPECT_TRUE(red);
  // A preview halves the viewport too.
  SceneRenderOptions pv;
  pv.downscale = 2;
  EXPECT_EQ(r.settings(1, pv).width, 8);
  EXPECT_FLOAT_EQ(r.settings(1, pv).step_vox, 2 * vs.step_vox);
  EXPECT_EQ(r.render(pv).width, 20);
}

TEST(Scene, TurntableFramesAreEvenlySpacedAndCloseTheCircle) {
  for (const int n : {1, 3, 8, 36}) {
    Camera c;
    c.azimuth_deg = -30;
    for (int k = 0; k <= n; ++k) {
      const double want = std::fmod(-30 + 360.0 * k / n + 720, 360);
      EXPECT_NEAR(turntable_camera(c, k, n).azimuth_deg, n == 1 ? -30 : want, 1e-9)
          << k << "/" << n;
    }
    // Frame n is frame 0, exactly (so a 360-degree turntable ends on its first frame).
    EXPECT_EQ(turntable_camera(c, n, n).azimuth_deg, turntable_camera(c, 0, n).azimuth_deg);
    Camera l;
    l.look_at = true;
    l.eye = {100, 20, 30};
    l.target = {5, 5, 5};
    const Camera l0 = turntable_camera(l, 0, n), ln = turntable_camera(l, n, n);
    EXPECT_EQ(l0.eye, ln.eye);
    EXPECT_EQ(l0.up, ln.up);
    if (n == 8) {  // a quarter turn is 2 frames of 8: eye (95, 15) about the target -> (-15, 95)
      const Camera q = turntable_camera(l, 2, 8);
      EXPECT_NEAR(q.eye[0], 5 - 15, 1e-9);
      EXPECT_NEAR(q.eye[1], 5 + 95, 1e-9);
      EXPECT_NEAR(q.eye[2], 30, 1e-12);
    }
  }
  // Rendered: frame N of an N-frame turntable is the first frame, pixel for pixel.
  const Files f;
  SceneRenderer r(Device::open(), f.parse(two_clusters(false)));
  SceneRenderOptions o0, on;
  o0.frames = on.frames = 6;
  on.frame = 6;
  EXPECT_EQ(r.render(o0).rgba, r.render(on).rgba);
  SceneRenderOptions o1 = o0;
  o1.frame = 1;
  EXPECT_NE(r.render(o0).rgba, r.render(o1).rgba);
}

TEST(Scene, CommandLineRendersSceneTurntableAndPreview) {
  const Files f;
  const std::string cli = std::string(VOXFUSE_CLI) + " render -q ";
  const std::string scene = f.dir + "/scene.json";
  std::ofstream(scene) << two_clusters(false);
  const std::string log = f.dir + "/log.txt";
  ASSERT_EQ(std::system((cli + scene + " -o " + f.dir + "/s.png > " + log).c_str()), 0);
  EXPECT_EQ(read_image(f.dir + "/s.png").width, 40);
  ASSERT_EQ(std::system((cli + scene + " --turntable 4 -o " + f.dir + "/tt > " + log).c_str()), 0);
  for (int k = 0; k < 4; ++k)
    EXPECT_TRUE(fs::exists(f.dir + "/tt/frame_00" + std::to_string(k) + ".png")) << k;
  EXPECT_FALSE(fs::exists(f.dir + "/tt/frame_004.png"));
  ASSERT_EQ(std::system((cli + scene + " --preview 4 -o " + f.dir + "/p.png > " + log).c_str()), 0);
  EXPECT_EQ(read_image(f.dir + "/p_preview.png").width, 10);
  EXPECT_EQ(read_image(f.dir + "/p.png").width, 40);
  std::ifstream in(log);
  const std::string text((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  EXPECT_NE(text.find("preview"), std::string::npos) << text;
  EXPECT_NE(text.find("full frame"), std::string::npos) << text;
  // The channel path takes --preview without a value (half resolution) too.
  ASSERT_EQ(std::system((cli + f.dir + "/a.nii.gz --size 24 24 --mode PF-OPP --preview -o " +
                         f.dir + "/c.png > " + log)
                            .c_str()),
            0);
  EXPECT_EQ(read_image(f.dir + "/c_preview.png").width, 12);
  // A bad scene fails with its path; channel options do not mix with a scene.
  std::ofstream(f.dir + "/bad.json") << R"({"clusters": [{"objects": [{"file": "a.nii.gz"}],
      "fusion": {"method": "PFX"}}]})";
  const std::string err = f.dir + "/err.txt";
  EXPECT_NE(std::system((cli + f.dir + "/bad.json 2> " + err).c_str()), 0);
  std::ifstream ein(err);
  const std::string etext((std::istreambuf_iterator<char>(ein)), std::istreambuf_iterator<char>());
  EXPECT_NE(etext.find("bad.json: clusters[0].fusion.method: unknown method \"PFX\""),
            std::string::npos)
      << etext;
  EXPECT_NE(std::system((cli + scene + " --mode PF-OPP -o x.png 2> /dev/null").c_str()), 0);
  EXPECT_NE(
      std::system((cli + scene + " --turntable 4 -o " + f.dir + "/t.png 2> /dev/null").c_str()), 0)
      << "with --turntable, -o is a folder";
  EXPECT_FALSE(fs::exists(f.dir + "/t.png"));
}

// A type error in every kind of field names its JSON path (and what was expected), on one
// line: numbers, positive numbers, integers (also out of int's range), booleans, strings,
// colours, arrays, objects, transfer functions, sizes; huge output sizes name the sizes.
TEST(Scene, TypeErrorsNameThePathForEveryFieldKind) {
  const Files f;
  const std::string obj = R"("objects": [{"file": "a.nii.gz"}])";
  const std::string fus = R"("fusion": {"method": "PF-OPP"})";
  auto top = [&](const std::string& t) {
    return "{" + t + R"(, "clusters": [{)" + obj + ", " + fus + "}]}";
  };
  auto cluster = [&](const std::string& c) {
    return R"({"clusters": [{)" + obj + ", " + fus + ", " + c + "}]}";
  };
  const std::vector<std::pair<std::string, std::string>> cases = {
      {top(R"("camera": {"azimuth": "east"})"),
       "scene.json: camera.azimuth: expected a number, got a string"},
      {top(R"("camera": {"distance": -5})"),
       "scene.json: camera.distance: -5 is outside (0, 1e+07] mm"},
      {top(R"("camera": {"fov": null})"), "scene.json: camera.fov: expected a number, got null"},
      {top(R"("camera": {"orthographic": 1})"),
       "scene.json: camera.orthographic: expected a boolean, got a number"},
      {top(R"("camera": 3)"), "scene.json: camera: expected an object, got a number"},
      {top(R"("camera": {"eye": [0, 0], "target": [0, 0, 0]})"),
       "scene.json: camera.eye: expected an array of 3 numbers, got 2"},
      {top(R"("preferences": {"skip_empty": "yes"})"),
       "scene.json: preferences.skip_empty: expected a boolean, got a string"},
      {top(R"("preferences": {"background": [0, 0, "black"]})"),
       "scene.json: preferences.background[2]: expected a number, got a string"},
      {top(R"("shading": {"model": true})"),
       "scene.json: shading.model: expected a string, got a boolean"},
      {top(R"("lights": {"direction": [0, 0, 1]})"),
       "scene.json: lights: expected an array of lights, got an object"},
      {top(R"("lights": [{"colour": "white"}])"),
       "scene.json: lights[0].colour: expected an array of 3 numbers, got a string"},
      {top(R"("output": {"size": [64.5, 48]})"),
       "scene.json: output.size[0]: expected an integer, got a number"},
      {top(R"("output": {"size": [1e30, 48]})"),
       "scene.json: output.size[0]: integer out of range, got 1e+30"},
      {top(R"("output": {"size": [100000, 48]})"),
       "scene.json: output.size: 100000x48 is larger than the 16384 pixels a side"},
      {top(R"("output": {"file": ["a.png"]})"),
       "scene.json: output.file: expected a string, got an array"},
      {cluster(R"("name": 7)"), "scene.json: clusters[0].name: expected a string, got a number"},
      {cluster(R"("viewport": [0, 0, "wide", 10])"),
       "scene.json: clusters[0].viewport[2]: expected an integer, got a string"},
      {cluster(R"("viewport": [2147483647, 0, 2147483647, 10])"),
       "scene.json: clusters[0].viewport: lies outside the 512x512 output image"},
      {R"({"clusters": [{"objects": [{"file": "a.nii.gz", "tf": 5}], )" + fus + "}]}",
       "scene.json: clusters[0].objects[0].tf: expected a transfer function (object) or a file "
       "name, got a number"},
      {R"({"clusters": [{"objects": [{"file": 5}], )" + fus + "}]}",
       "scene.json: clusters[0].objects[0].file: expected a string, got a number"},
      {R"({"clusters": [{"objects": [{"file": "a.nii.gz"}], "fusion": {"method": "PF-OPP", "decision": "fixed", "index": 0.5}}]})",
       "scene.json: clusters[0].fusion.index: expected an integer, got a number"},
      {R"({"clusters": [{"probabilities": "probs", "materials": [1], "fusion": {"method": "composed"}}]})",
       "scene.json: clusters[0].materials: expected an object of tissue names, got an array"},
      {R"({"clusters": [{"probabilities": "probs", "materials": {"bone": {"colour": [1, 1]}}, "fusion": {"method": "composed"}}]})",
       "scene.json: clusters[0].materials.bone.colour: expected an array of 3 numbers, got 2"},
      {R"({"clusters": "all"})", "scene.json: clusters: expected a non-empty array of clusters"},
      {"[1, 2]", "scene.json: scene: expected an object, got an array"},
  };
  for (const auto& [text, want] : cases) {
    const std::string got = f.error(text);
    EXPECT_EQ(got.substr(0, want.size()), want) << "scene: " << text;
    EXPECT_EQ(got.find('\n'), std::string::npos) << got;
  }
}

TEST(Scene, ShadingFunctionsGradientsAndConstantOpacityParseAndInherit) {
  const Files f;
  const Scene s = f.parse(R"({
  "shading": {"model": "hybrid", "hybrid_gradient": 0.3, "colour": "value",
              "depth_cue": {"strength": 0.7, "near": 10, "far": 90},
              "attenuation": [1, 0.02, 0.001]},
  "lights": [{"position": [10, 0, 5], "colour": [1, 0.9, 0.8]}, {"direction": [0, 1, 1]}],
  "preferences": {"gradient": {"method": "central", "on_the_fly": true, "of": "norm"}},
  "clusters": [
    {"objects": [{"file": "a.nii.gz", "constant_opacity": 0.25}, {"file": "b.nii.gz"}],
     "fusion": {"method": "SF-MPP"}},
    {"objects": [{"file": "a.nii.gz"}], "fusion": {"method": "PF-OPP"},
     "shading": {"model": "emission", "depth_cue": 0.5},
     "preferences": {"gradient": {"method": "forward"}, "sampling": "buffers"}}]})");
  const SceneCluster& a = s.clusters[0];
  EXPECT_EQ(a.view.shading.model, ShadingModel::Hybrid);
  EXPECT_TRUE(a.view.shading.phong);
  EXPECT_FLOAT_EQ(a.view.shading.hybrid_gradient, 0.3f);
  EXPECT_TRUE(a.view.shading.grey_value);
  EXPECT_FLOAT_EQ(a.view.shading.depth_cue, 0.7f);
  EXPECT_DOUBLE_EQ(a.view.shading.cue_near_mm, 10);
  EXPECT_DOUBLE_EQ(a.view.shading.cue_far_mm, 90);
  EXPECT_FLOAT_EQ(a.view.shading.attenuation[1], 0.02f);
  ASSERT_EQ(a.view.lights.size(), 2u);
  EXPECT_TRUE(a.view.lights[0].point);
  EXPECT_FLOAT_EQ(a.view.lights[0].position[0], 10);
  EXPECT_FALSE(a.view.lights[1].point);
  EXPECT_EQ(a.view.prefs.gradient, GradientMethod::Central);
  EXPECT_TRUE(a.view.prefs.gradient_on_the_fly);
  EXPECT_TRUE(a.view.prefs.gradient_of_norm);
  EXPECT_FLOAT_EQ(a.objects[0].constant_opacity, 0.25f);
  EXPECT_LT(a.objects[1].constant_opacity, 0);
  // The second cluster overrides the model, the strength and the method, inherits the rest.
  const SceneCluster& b = s.clusters[1];
  EXPECT_EQ(b.view.shading.model, ShadingModel::EmissionOnly);
  EXPECT_FALSE(b.view.shading.phong);
  EXPECT_FLOAT_EQ(b.view.shading.depth_cue, 0.5f);
  EXPECT_DOUBLE_EQ(b.view.shading.cue_far_mm, 90);
  EXPECT_TRUE(b.view.shading.grey_value);
  EXPECT_EQ(b.view.prefs.gradient, GradientMethod::Forward);
  EXPECT_TRUE(b.view.prefs.gradient_on_the_fly);
  EXPECT_EQ(a.view.prefs.sampling, Sampling::Auto);
  EXPECT_EQ(b.view.prefs.sampling, Sampling::Buffers);
  // Errors name the JSON path.
  auto with = [](const std::string& extra) {
    return R"({"clusters": [{"objects": [{"file": "a.nii.gz"}], "fusion": {"method": "PF-OPP"}, )" +
           extra + "}]}";
  };
  const std::vector<std::pair<std::string, std::string>> cases = {
      {with(R"("shading": {"model": "toon"})"),
       "scene.json: clusters[0].shading.model: unknown shading model \"toon\""},
      {with(R"("shading": {"colour": "rainbow"})"),
       "scene.json: clusters[0].shading.colour: expected \"table\" or \"value\""},
      {with(R"("shading": {"depth_cue": 2})"),
       "scene.json: clusters[0].shading.depth_cue: 2 is outside [0, 1]"},
      {with(R"("shading": {"depth_cue": {"near": 5}})"),
       "scene.json: clusters[0].shading.depth_cue: give both near and far, or neither"},
      {with(R"("shading": {"attenuation": [0, 0, 0]})"),
       "scene.json: clusters[0].shading.attenuation: a, b, c of 1 / (a + b d + c d^2) must be"},
      {with(R"("lights": [{"direction": [0, 0, 1], "position": [0, 0, 0]}])"),
       "scene.json: clusters[0].lights[0]: a light has a direction (directional) or a position"},
      {with(R"("preferences": {"gradient": {"method": "sobol"}})"),
       "scene.json: clusters[0].preferences.gradient.method: unknown gradient method \"sobol\""},
      {with(R"("preferences": {"sampling": "textures"})"),
       "scene.json: clusters[0].preferences.sampling: unknown sampling \"textures\""},
      {with(R"("preferences": {"gradient": {"of": "sum"}})"),
       "scene.json: clusters[0].preferences.gradient.of: expected \"components\" or \"norm\""},
      {R"({"clusters": [{"objects": [{"file": "a.nii.gz", "constant_opacity": 3}], "fusion": {"method": "PF-OPP"}}]})",
       "scene.json: clusters[0].objects[0].constant_opacity: 3 is outside [0, 1]"},
  };
  for (const auto& [text, want] : cases) {
    const std::string got = f.error(text);
    EXPECT_EQ(got.substr(0, want.size()), want) << "scene: " << text;
    EXPECT_EQ(got.find('\n'), std::string::npos) << got;
  }
}

TEST(Scene, ShadingOptionsReachTheRenderer) {
  // The same cluster with and without depth cueing toward a blue background, and with a
  // constant opacity: each changes the image, so the scene's keys reach the settings.
  const Files f;
  auto scene = [](const std::string& shading, const std::string& object) {
    return R"({"output": {"size": [32, 32]}, "preferences": {"background": [0, 0, 1]},
      "clusters": [{"objects": [{"file": "a.nii.gz", "tf": {"points": [[0, 1, 0, 0, 0],
      [0.5, 1, 0.5, 0, 0.3]]})" +
           object + R"(}], "fusion": {"method": "PF-OPP"}, "shading": {)" + shading + "}}]}";
  };
  auto device = Device::open();
  auto differ = [](const Image& a, const Image& b) {
    double m = 0;
    for (size_t i = 0; i < a.rgba.size(); ++i)
      m = std::max(m, double(std::fabs(a.rgba[i] - b.rgba[i])));
    return m;
  };
  const Image plain = SceneRenderer(device, f.parse(scene(R"("model": "phong")", ""))).render();
  const Image cued =
      SceneRenderer(device, f.parse(scene(R"("model": "phong", "depth_cue": 1)", ""))).render();
  const Image constant =
      SceneRenderer(device, f.parse(scene(R"("model": "phong")", R"(, "constant_opacity": 1)")))
          .render();
  const Image emission =
      SceneRenderer(device, f.parse(scene(R"("model": "emission")", ""))).render();
  EXPECT_GT(differ(plain, cued), 0.05);
  EXPECT_GT(differ(plain, constant), 0.05);
  EXPECT_GT(differ(plain, emission), 0.05);
}

// P&GF compares the channels' |g|; with the gradient of the norm every |g| would be the same,
// so the scene is refused at parse time, naming the method and where the norm was set.
TEST(Scene, PgfRefusesTheGradientOfTheNorm) {
  const Files f;
  const std::string objects = R"("objects": [{"file": "a.nii.gz"}, {"file": "b.nii.gz"}])";
  const std::string norm = R"("preferences": {"gradient": {"of": "norm"}})";
  const std::string want =
      "P&GF fusion's max decision compares per-channel gradient magnitudes; "
      "preferences.gradient.of \"norm\" gives every channel the same one";
  EXPECT_EQ(f.error("{" + norm + R"(, "clusters": [{)" + objects +
                    R"(, "fusion": {"method": "P&GF-OPP"}}]})"),
            "scene.json: clusters[0].fusion.method: " + want);
  EXPECT_EQ(f.error(R"({"clusters": [{"fusion": {"method": "PF-OPP"}, )" + objects + "}, {" +
                    objects + ", " + norm + R"(, "fusion": {"method": "P&GF-MPP"}}]})"),
            "scene.json: clusters[1].fusion.method: P&GF fusion's max decision compares "
            "per-channel gradient magnitudes; clusters[1].preferences.gradient.of \"norm\" gives "
            "every channel the same one");
  // A fixed choice or an expression may read the norm's |g|.
  EXPECT_EQ(f.error("{" + norm + R"(, "clusters": [{)" + objects +
                    R"(, "fusion": {"method": "P&GF-OPP", "decision": "fixed", "index": 1}}]})"),
            "");
  EXPECT_EQ(f.error("{" + norm + R"(, "clusters": [{)" + objects +
                    R"(, "fusion": {"method": "P&GF-OPP",
                                    "decision": {"expression": "g1 > 40 ? 2 : 1"}}}]})"),
            "");
  // Per component (the default, or set over the scene's norm) and other methods parse.
  EXPECT_EQ(f.error(R"({"clusters": [{)" + objects + R"(, "fusion": {"method": "P&GF-OPP"}}]})"),
            "");
  EXPECT_EQ(f.error("{" + norm + R"(, "clusters": [{)" + objects +
                    R"(, "preferences": {"gradient": {"of": "components"}},
                    "fusion": {"method": "P&GF-MPP"}}, {)" +
                    objects + R"(, "fusion": {"method": "SF-MPP"}}]})"),
            "");
}

// Per-object and per-material "surface" blocks: each field given overrides, the others come
// from the cluster's shading (itself over the scene's); errors name the JSON path; and the
// blocks reach the renderer (an object's own ks changes the image, the cluster's values
// written out as a block do not).
TEST(Scene, SurfacesInheritFieldByFieldAndReachTheRenderer) {
  const Files f;
  const Scene s = f.parse(R"({
  "shading": {"ka": 0.2, "ks": 0.4, "shininess": 30},
  "clusters": [
    {"objects": [{"file": "a.nii.gz"}, {"file": "b.nii.gz", "surface": {"ks": 0.9, "shininess": 5}}],
     "shading": {"kd": 0.6}, "fusion": {"method": "SF-MPP"}},
    {"probabilities": "probs", "fusion": {"method": "composed"},
     "materials": {"soft": {"opacity": 0.3, "surface": {"ka": 0}}}}]})");
  const SceneCluster& a = s.clusters[0];
  const Surface& plain = a.objects[0].surface;
  EXPECT_FLOAT_EQ(plain.ka, 0.2f);  // the scene's
  EXPECT_FLOAT_EQ(plain.kd, 0.6f);  // the cluster's
  EXPECT_FLOAT_EQ(plain.ks, 0.4f);
  EXPECT_FLOAT_EQ(plain.shininess, 30);
  const Surface& own = a.objects[1].surface;
  EXPECT_FLOAT_EQ(own.ka, 0.2f);
  EXPECT_FLOAT_EQ(own.kd, 0.6f);
  EXPECT_FLOAT_EQ(own.ks, 0.9f);
  EXPECT_FLOAT_EQ(own.shininess, 5);
  const SceneCluster& b = s.clusters[1];
  ASSERT_EQ(b.surfaces.size(), 2u);  // prob_bone, prob_soft
  EXPECT_FLOAT_EQ(b.surfaces[0].ka, 0.2f);
  EXPECT_FLOAT_EQ(b.surfaces[1].ka, 0.0f);
  EXPECT_FLOAT_EQ(b.surfaces[1].kd, 0.75f);  // the default shading's
  EXPECT_FLOAT_EQ(b.surfaces[1].ks, 0.4f);

  auto with = [](const std::string& surface) {
    return R"({"clusters": [{"objects": [{"file": "a.nii.gz"}, {"file": "b.nii.gz", "surface": )" +
           surface + R"(}], "fusion": {"method": "PF-OPP"}}]})";
  };
  const std::vector<std::pair<std::string, std::string>> cases = {
      {with(R"({"ks": -0.5})"),
       "scene.json: clusters[0].objects[1].surface.ks: -0.5 is outside [0, 1000]"},
      {R"({"shading": {"kd": -1}, "clusters": [{"objects": [{"file": "a.nii.gz"}],
          "fusion": {"method": "PF-OPP"}}]})",
       "scene.json: shading.kd: -1 is outside [0, 1000]"},
      {with(R"({"shininess": 0})"),
       "scene.json: clusters[0].objects[1].surface.shininess: 0 is outside (0, 10000]"},
      {with(R"({"kd": "high"})"),
       "scene.json: clusters[0].objects[1].surface.kd: expected a number, got a string"},
      {with(R"({"gloss": 1})"), "scene.json: clusters[0].objects[1].surface.gloss: unknown key"},
      {with("3"), "scene.json: clusters[0].objects[1].surface: expected an object, got a number"},
      {R"({"clusters": [{"probabilities": "probs", "fusion": {"method": "composed"},
          "materials": {"bone": {"surface": {"ka": -1}}}}]})",
       "scene.json: clusters[0].materials.bone.surface.ka: -1 is outside [0, 1000]"}};
  for (const auto& [text, want] : cases) {
    const std::string got = f.error(text);
    EXPECT_EQ(got.rfind(want, 0), 0u) << "got: " << got << "\nwant: " << want;
    EXPECT_EQ(got.find('\n'), std::string::npos);
  }

  // Rendered: a.nii.gz with a red ramp under a headlight.
  auto scene = [](const std::string& surface) {
    return R"({"output": {"size": [32, 32]}, "shading": {"ks": 0.25, "shininess": 24},
      "clusters": [{"objects": [{"file": "a.nii.gz", "tf": {"points": [[0, 1, 0, 0, 0],
      [0.5, 0.6, 0.2, 0.1, 0.5]]})" +
           surface + R"(}], "fusion": {"method": "PF-OPP"}}]})";
  };
  auto device = Device::open();
  auto differ = [](const Image& x, const Image& y) {
    double m = 0;
    for (size_t i = 0; i < x.rgba.size(); ++i)
      m = std::max(m, double(std::fabs(x.rgba[i] - y.rgba[i])));
    return m;
  };
  const Image base = SceneRenderer(device, f.parse(scene(""))).render();
  const Image same =
      SceneRenderer(device, f.parse(scene(R"(, "surface": {"ks": 0.25, "shininess": 24})")))
          .render();
  const Image glossy =
      SceneRenderer(device, f.parse(scene(R"(, "surface": {"ks": 1, "shininess": 2})"))).render();
  EXPECT_EQ(differ(base, same), 0.0);
  EXPECT_GT(differ(base, glossy), 0.05);
  // A transparent material is dropped with its surface: the visible one keeps its own.
  const Scene probs = f.parse(R"({"clusters": [{"probabilities": "probs",
      "fusion": {"method": "composed"}, "materials": {"bone": {"opacity": 0},
      "soft": {"opacity": 0.3, "surface": {"ka": 0}}}}]})");
  const RenderSettings st = SceneRenderer(device, probs).settings(0, {});
  ASSERT_EQ(st.materials.size(), 1u);
  ASSERT_EQ(st.surfaces.size(), 1u);
  EXPECT_FLOAT_EQ(st.surfaces[0].ka, 0);
  EXPECT_FLOAT_EQ(st.surfaces[0].kd, 0.75f);
}

// Nested tissues (a core, a shell around it, an outer shell): the palette's opacities grade
// from the outermost (0.02) to the innermost (0.3), whatever the files' order; a named or
// user-set material keeps its own.
TEST(SceneDefaults, OpacitiesGradeByDepth) {
  const Grid g = ball({10, 10, 10}, 1).grid;
  const int64_t G = g.voxels();
  std::vector<float> planar(3 * G, 0.0f);
  for (int z = 0; z < 20; ++z)
    for (int y = 0; y < 20; ++y)
      for (int x = 0; x < 20; ++x) {
        const double r = std::hypot(x - 9.5, y - 9.5, z - 9.5);
        const int k = r < 3 ? 2 : r < 6 ? 0 : r < 9 ? 1 : -1;  // core 2, shell 0, outer 1
        if (k >= 0) planar[k * G + g.index(x, y, z)] = 1.0f;
      }
  std::vector<Material> mats = {default_material("1", 0), default_material("2", 1),
                                default_material("3", 2)};
  grade_opacities_by_depth(g, planar.data(), 3, {true, true, true}, &mats);
  EXPECT_FLOAT_EQ(mats[1].opacity, 0.02f);  // outermost
  EXPECT_NEAR(mats[0].opacity, 0.02 * std::sqrt(15.0), 1e-6);
  EXPECT_FLOAT_EQ(mats[2].opacity, 0.3f);  // innermost
  // Only the graded ones change; one graded material alone keeps its opacity.
  std::vector<Material> some = {
      default_material("1", 0), {{1, 1, 1}, 0.7f}, default_material("3", 2)};
  grade_opacities_by_depth(g, planar.data(), 3, {true, false, true}, &some);
  EXPECT_FLOAT_EQ(some[1].opacity, 0.7f);
  EXPECT_FLOAT_EQ(some[0].opacity, 0.02f);
  EXPECT_FLOAT_EQ(some[2].opacity, 0.3f);
  std::vector<Material> one = {default_material("1", 0), {{1, 1, 1}, 0.7f}};
  grade_opacities_by_depth(g, planar.data(), 2, {true, false}, &one);
  EXPECT_FLOAT_EQ(one[0].opacity, default_material("1", 0).opacity);
}

// A classification's outlier class is named "lesion" by its folder's report, and gets its
// own material (not a depth-graded palette one); the other maps keep their class numbers.
TEST(SceneDefaults, TheOutlierClassIsTheLesionMaterial) {
  const std::string dir = test::scratch_dir();
  for (int k = 1; k <= 3; ++k)
    write_nifti(dir + "/prob_" + std::to_string(k) + ".nii.gz", ball({10, 10, 10}, 2.0 * k));
  std::ofstream(dir + "/report.json")
      << R"({"outputs": {"probabilities": ["prob_1.nii.gz", "prob_2.nii.gz", "prob_3.nii.gz"]},
             "class_names": ["class 1", "class 2", "lesion"]})";
  const std::vector<std::string> files = probability_files(dir);
  ASSERT_EQ(files.size(), 3u);
  EXPECT_EQ(tissue_of(files[0]), "1");
  EXPECT_EQ(tissue_of(files[1]), "2");
  EXPECT_EQ(tissue_of(files[2]), "lesion");
  ASSERT_NE(tissue_material("lesion"), nullptr);
  EXPECT_GT(tissue_material("lesion")->opacity, 0.3f);
  // A scene on the folder: the lesion's material is the table's, the others the palette's.
  const Scene s = parse_scene(
      R"({"clusters": [{"probabilities": ")" + dir + R"(", "fusion": {"method": "composed"}}]})",
      "scene.json", "/");
  ASSERT_EQ(s.clusters[0].materials.size(), 3u);
  EXPECT_EQ(s.clusters[0].materials[2].opacity, tissue_material("lesion")->opacity);
  EXPECT_EQ(s.clusters[0].materials[0].opacity, default_material("1", 0).opacity);
}
