// Scene files (the second paper's scene -> clusters -> objects hierarchy): JSON parsed and
// validated into plain structs with JSON-path errors, camera / lights / preferences / shading
// inherited down the levels (defaults: scene_defaults.cpp; rendering: scene_render.cpp).
#include <algorithm>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <limits>
#include <nlohmann/json.hpp>
#include <numeric>
#include <sstream>

#include "core/limits.hpp"
#include "voxfuse/errors.hpp"
#include "voxfuse/scene.hpp"
#include "voxfuse/study.hpp"

namespace voxfuse {
namespace {

namespace fs = std::filesystem;
using nlohmann::json;

const char* type_of(const json& j) {
  switch (j.type()) {
    case json::value_t::null:
      return "null";
    case json::value_t::boolean:
      return "a boolean";
    case json::value_t::string:
      return "a string";
    case json::value_t::array:
      return "an array";
    case json::value_t::object:
      return "an object";
    default:
      return "a number";
  }
}

// Reads one JSON document against its paths; every error is "<where>: <path>: <message>".
struct Reader {
  std::string where, base;

  [[noreturn]] void fail(const std::string& path, const std::string& msg) const {
    throw Error(where + ": " + (path.empty() ? "" : path + ": ") + msg);
  }
  static std::string key(const std::string& path, const std::string& k) {
    return path.empty() ? k : path + "." + k;
  }
  static std::string at(const std::string& path, size_t i) {
    return path + "[" + std::to_string(i) + "]";
  }
  void expect(bool ok, const json& j, const std::string& path, const char* what) const {
    if (!ok) fail(path, std::string("expected ") + what + ", got " + type_of(j));
  }
  // j must be an object holding only `allowed` keys.
  void keys(const json& j, const std::string& path,
            std::initializer_list<const char*> allowed) const {
    expect(j.is_object(), j, path.empty() ? "scene" : path, "an object");
    for (const auto& item : j.items()) {
      // (A named copy: C++17 lambdas cannot capture structured bindings, clang refuses it.)
      const std::string k = item.key();
      if (std::none_of(allowed.begin(), allowed.end(), [&](const char* a) { return k == a; })) {
        std::string list;
        for (const char* a : allowed) list += std::string(list.empty() ? "" : ", ") + a;
        fail(key(path, k), "unknown key (expected one of " + list + ")");
      }
    }
  }
  double number(const json& j, const std::string& path) const {
    expect(j.is_number(), j, path, "a number");
    return j.get<double>();
  }
  // A number in r (the range table, core/limits.hpp), else "PATH: 1e+30 is outside ...".
  double ranged(const json& j, const std::string& path, const limits::Range& r) const {
    const double v = number(j, path);
    const std::string why = limits::problem(v, r);
    if (!why.empty()) fail(path, why);
    return v;
  }
  int integer(const json& j, const std::string& path) const {
    expect(j.is_number() && std::floor(j.get<double>()) == j.get<double>(), j, path, "an integer");
    // Converting a double beyond int's range is undefined behaviour: refuse it first.
    const double v = j.get<double>();
    if (v < std::numeric_limits<int>::min() || v > std::numeric_limits<int>::max())
      fail(path, "integer out of range, got " + j.dump());
    return static_cast<int>(v);
  }
  bool boolean(const json& j, const std::string& path) const {
    expect(j.is_boolean(), j, path, "a boolean");
    return j.get<bool>();
  }
  std::string string(const json& j, const std::string& path) const {
    expect(j.is_string(), j, path, "a string");
    return j.get<std::string>();
  }
  // An array of n numbers (n_alt: an accepted other length, e.g. rgb or rgba).
  std::vector<double> numbers(const json& j, const std::string& path, size_t n,
                              size_t n_alt = 0) const {
    const std::string what =
        std::to_string(n) + (n_alt ? " or " + std::to_string(n_alt) : "") + " numbers";
    expect(j.is_array(), j, path, ("an array of " + what).c_str());
    if (j.size() != n && (n_alt == 0 || j.size() != n_alt))
      fail(path, "expected an array of " + what + ", got " + std::to_string(j.size()));
    std::vector<double> out;
    for (size_t i = 0; i < j.size(); ++i) out.push_back(number(j[i], at(path, i)));
    return out;
  }
  std::vector<double> numbers(const json& j, const std::string& path, size_t n, size_t n_alt,
                              const limits::Range& r) const {
    const auto v = numbers(j, path, n, n_alt);
    for (size_t i = 0; i < v.size(); ++i) ranged(j[i], at(path, i), r);
    return v;
  }
  std::array<float, 3> rgb(const json& j, const std::string& path,
                           const limits::Range& r = limits::kUnit) const {
    const auto v = numbers(j, path, 3, 0, r);
    return {float(v[0]), float(v[1]), float(v[2])};
  }
  std::string file(const json& j, const std::string& path, bool folder = false) const {
    const std::string name = string(j, path);
    fs::path p(name);
    if (p.is_relative() && !base.empty()) p = fs::path(base) / p;
    if (folder ? !fs::is_directory(p) : !fs::is_regular_file(p))
      fail(path, std::string(folder ? "no such folder" : "no such file") + " \"" + name + "\"");
    return p.string();
  }

  // A volume as the commands take it: a file, a DICOM series folder (or DICOMDIR), or
  // PATH#ID picking one series of PATH (`voxfuse info PATH` lists them).
  std::string volume_file(const json& j, const std::string& path) const {
    const std::string name = string(j, path);
    auto resolved = [&](const std::string& f) {
      fs::path p(f);
      if (p.is_relative() && !base.empty()) p = fs::path(base) / p;
      return p;
    };
    if (fs::exists(resolved(name))) return resolved(name).string();  // a '#' of its own name
    const size_t hash = name.rfind('#');
    const std::string at = hash == std::string::npos ? name : name.substr(0, hash);
    if (!fs::exists(resolved(at))) fail(path, "no such file \"" + at + "\"");
    return resolved(at).string() + name.substr(at.size());
  }

  // "transform": a file, or {"file": ..., "reference": ...} (an FSL FLIRT .mat's -ref image).
  void transform(const json& j, const std::string& path, SceneObject& o) const {
    if (j.is_string()) {
      o.transform = file(j, path);
      return;
    }
    expect(j.is_object(), j, path, "a transform file or {\"file\", \"reference\"}");
    keys(j, path, {"file", "reference"});
    if (!j.contains("file")) fail(path, "missing key \"file\"");
    o.transform = file(j["file"], key(path, "file"));
    if (j.contains("reference"))
      o.transform_reference = file(j["reference"], key(path, "reference"));
  }

  // "grids": how objects on their own grids meet on one reference grid.
  void grids(const json& j, const std::string& path, SceneCluster& c) const {
    keys(j, path, {"reference", "interpolation", "same_frame"});
    if (j.contains("reference")) {
      const json& r = j["reference"];
      c.grid = r.is_number_integer() ? std::to_string(r.get<int64_t>())
                                     : string(r, key(path, "reference"));
    }
    if (j.contains("interpolation")) {
      const std::string ip = key(path, "interpolation");
      c.interpolation = string(j["interpolation"], ip);
      if (c.interpolation != "trilinear" && c.interpolation != "sinc")
        fail(ip, "unknown interpolation \"" + c.interpolation + "\" (expected trilinear or sinc)");
    }
    if (j.contains("same_frame")) c.same_frame = boolean(j["same_frame"], key(path, "same_frame"));
  }

  // ---- the inheritable blocks: each starts from the parent's value ----
  void camera(const json& j, const std::string& path, Camera& c) const {
    keys(j, path,
         {"azimuth", "elevation", "distance", "fov", "orthographic", "ortho_height", "zoom", "eye",
          "target", "up", "fit"});
    const bool orbit = j.contains("azimuth") || j.contains("elevation") || j.contains("distance");
    const bool look = j.contains("eye") || j.contains("target");
    if (orbit && look) fail(path, "give azimuth / elevation / distance or eye / target, not both");
    if (orbit) c.look_at = false;
    if (j.contains("azimuth"))
      c.azimuth_deg = ranged(j["azimuth"], key(path, "azimuth"), limits::kAzimuth);
    if (j.contains("elevation"))
      c.elevation_deg = ranged(j["elevation"], key(path, "elevation"), limits::kElevation);
    if (j.contains("distance"))
      c.distance_mm = ranged(j["distance"], key(path, "distance"), limits::kDistance);
    if (j.contains("fov")) c.fov_deg = ranged(j["fov"], key(path, "fov"), limits::kFov);
    if (j.contains("orthographic"))
      c.orthographic = boolean(j["orthographic"], key(path, "orthographic"));
    if (j.contains("ortho_height"))
      c.ortho_height_mm = ranged(j["ortho_height"], key(path, "ortho_height"), limits::kDistance);
    if (j.contains("zoom")) c.zoom = ranged(j["zoom"], key(path, "zoom"), limits::kZoom);
    auto vec3 = [&](const char* k, std::array<double, 3>& v) {
      if (!j.contains(k)) return;
      const auto n = numbers(j[k], key(path, k), 3, 0,
                             std::string(k) == "up" ? limits::kDirection : limits::kPosition);
      v = {n[0], n[1], n[2]};
    };
    if (look) {
      if (!c.look_at && !(j.contains("eye") && j.contains("target")))
        fail(path, "a look-at camera needs both eye and target");
      c.look_at = true;
    }
    vec3("eye", c.eye);
    vec3("target", c.target);
    vec3("up", c.up);
    if (j.contains("fit")) {
      const std::string p = key(path, "fit");
      const json& f = j["fit"];
      if (f.is_string()) {
        const std::string name = f.get<std::string>();
        if (name != "occupied" && name != "grid")
          fail(p, "\"" + name + "\" (expected occupied, grid or {\"centre\", \"radius\"})");
        c.fit = name == "grid" ? CameraFit::Grid : CameraFit::Occupied;
      } else {
        expect(f.is_object(), f, p, "a string or an object");
        keys(f, p, {"centre", "radius"});
        if (!f.contains("centre") || !f.contains("radius"))
          fail(p, "a sphere needs both centre and radius");
        const auto centre = numbers(f["centre"], key(p, "centre"), 3, 0, limits::kPosition);
        const double radius = ranged(f["radius"], key(p, "radius"), limits::kFitRadius);
        c.fit = CameraFit::Sphere;
        c.fit_sphere = {centre[0], centre[1], centre[2], radius};
      }
    }
  }
  std::vector<Light> lights(const json& j, const std::string& path) const {
    expect(j.is_array(), j, path, "an array of lights");
    std::vector<Light> out;
    for (size_t i = 0; i < j.size(); ++i) {
      const std::string p = at(path, i);
      keys(j[i], p, {"direction", "position", "colour"});
      Light l;
      if (j[i].contains("direction") && j[i].contains("position"))
        fail(p, "a light has a direction (directional) or a position (point), not both");
      if (j[i].contains("direction"))
        l.direction = rgb(j[i]["direction"], key(p, "direction"), limits::kDirection);
      if (j[i].contains("position")) {
        l.point = true;
        l.position = rgb(j[i]["position"], key(p, "position"), limits::kPosition);
      }
      if (j[i].contains("colour"))
        l.colour = rgb(j[i]["colour"], key(p, "colour"), limits::kCoefficient);
      out.push_back(l);
    }
    if (out.size() > 4) fail(path, "at most 4 lights, got " + std::to_string(out.size()));
    return out;
  }
  void preferences(const json& j, const std::string& path, ScenePreferences& p) const {
    keys(j, path,
         {"step", "early_termination", "skip_empty", "ref_mm", "depth_alpha", "background",
          "gradient", "sampling"});
    if (j.contains("gradient")) {
      const json& g = j["gradient"];
      const std::string gp = key(path, "gradient");
      keys(g, gp, {"method", "on_the_fly", "of"});
      if (g.contains("method")) {
        try {
          p.gradient = parse_gradient_method(string(g["method"], key(gp, "method")));
        } catch (const Error& e) {
          fail(key(gp, "method"), e.what());
        }
      }
      if (g.contains("on_the_fly"))
        p.gradient_on_the_fly = boolean(g["on_the_fly"], key(gp, "on_the_fly"));
      if (g.contains("of")) {
        const std::string of = string(g["of"], key(gp, "of"));
        if (of != "components" && of != "norm")
          fail(key(gp, "of"), "expected \"components\" or \"norm\", got \"" + of + "\"");
        p.gradient_of_norm = of == "norm";
      }
    }
    if (j.contains("step")) p.step_vox = float(ranged(j["step"], key(path, "step"), limits::kStep));
    if (j.contains("early_termination")) {
      const json& e = j["early_termination"];
      const std::string ep = key(path, "early_termination");
      if (e.is_boolean()) {
        p.term_alpha = e.get<bool>() ? 0.99f : 2.0f;
      } else {
        expect(e.is_number(), e, ep, "a number in (0, 1] or a boolean");
        const double t = e.get<double>();
        if (!(t > 0 && t <= 1)) fail(ep, "must lie in (0, 1], got " + e.dump());
        p.term_alpha = float(t);
      }
    }
    if (j.contains("skip_empty")) p.skip_empty = boolean(j["skip_empty"], key(path, "skip_empty"));
    if (j.contains("sampling")) {
      try {
        p.sampling = parse_sampling(string(j["sampling"], key(path, "sampling")));
      } catch (const Error& e) {
        fail(key(path, "sampling"), e.what());
      }
    }
    if (j.contains("ref_mm"))
      p.ref_mm = ranged(j["ref_mm"], key(path, "ref_mm"), limits::kRefLength);
    if (j.contains("depth_alpha"))
      p.depth_alpha = float(ranged(j["depth_alpha"], key(path, "depth_alpha"), limits::kAlpha));
    if (j.contains("background")) {
      const auto b = numbers(j["background"], key(path, "background"), 3, 4, limits::kUnit);
      p.background = {float(b[0]), float(b[1]), float(b[2]), b.size() == 4 ? float(b[3]) : 1.0f};
    }
  }
  // A shading coefficient path.name (>= 0) when j gives it, else v.
  float coefficient(const json& j, const std::string& path, const char* name, float v) const {
    if (!j.contains(name)) return v;
    return float(ranged(j[name], key(path, name), limits::kCoefficient));
  }
  void shading(const json& j, const std::string& path, SceneShading& s) const {
    keys(j, path,
         {"model", "ka", "kd", "ks", "shininess", "hybrid_gradient", "colour", "depth_cue",
          "attenuation"});
    if (j.contains("model")) {
      const std::string m = string(j["model"], key(path, "model"));
      try {
        s.model = parse_shading_model(m);
      } catch (const Error& e) {
        fail(key(path, "model"), e.what());
      }
      s.phong = s.model == ShadingModel::Phong || s.model == ShadingModel::Hybrid;
    }
    if (j.contains("hybrid_gradient"))
      s.hybrid_gradient = float(
          ranged(j["hybrid_gradient"], key(path, "hybrid_gradient"), limits::kHybridGradient));
    if (j.contains("colour")) {
      const std::string c = string(j["colour"], key(path, "colour"));
      if (c != "table" && c != "value")
        fail(key(path, "colour"), "expected \"table\" or \"value\", got \"" + c + "\"");
      s.grey_value = c == "value";
    }
    if (j.contains("depth_cue")) {
      // A strength in [0, 1], or {"strength", "near", "far"} (mm along the view direction).
      const json& d = j["depth_cue"];
      const std::string dp = key(path, "depth_cue");
      const json& sj = d.is_object() ? d.value("strength", json(1.0)) : d;
      if (d.is_object()) {
        keys(d, dp, {"strength", "near", "far"});
        if (d.contains("near") != d.contains("far")) fail(dp, "give both near and far, or neither");
        if (d.contains("near")) {
          s.cue_near_mm = ranged(d["near"], key(dp, "near"), limits::kPosition);
          s.cue_far_mm = ranged(d["far"], key(dp, "far"), limits::kPosition);
          if (!(s.cue_near_mm >= 0 && s.cue_far_mm > s.cue_near_mm))
            fail(dp, "needs 0 <= near < far");
        }
      }
      const std::string sp = d.is_object() ? key(dp, "strength") : dp;
      s.depth_cue = float(ranged(sj, sp, limits::kDepthCue));
    }
    if (j.contains("attenuation")) {
      const std::string ap = key(path, "attenuation");
      const auto a = numbers(j["attenuation"], ap, 3, 0, limits::kAttenuation);
      if (!(a[0] >= 0 && a[1] >= 0 && a[2] >= 0 && a[0] + a[1] + a[2] > 0))
        fail(ap, "a, b, c of 1 / (a + b d + c d^2) must be >= 0 and not all 0");
      s.attenuation = {float(a[0]), float(a[1]), float(a[2])};
    }
    s.ka = coefficient(j, path, "ka", s.ka);
    s.kd = coefficient(j, path, "kd", s.kd);
    s.ks = coefficient(j, path, "ks", s.ks);
    if (j.contains("shininess"))
      s.shininess = float(ranged(j["shininess"], key(path, "shininess"), limits::kShininess));
  }
  // The shading's coefficients as a material's surface.
  static Surface shading_surface(const SceneShading& sh) {
    return {sh.ka, sh.kd, sh.ks, sh.shininess};
  }
  // An object's or material's "surface" block: each coefficient it gives (>= 0, shininess
  // > 0) over the cluster's shading ones.
  Surface surface(const json& j, const std::string& path, const SceneShading& sh) const {
    keys(j, path, {"ka", "kd", "ks", "shininess"});
    Surface k = shading_surface(sh);
    k.ka = coefficient(j, path, "ka", k.ka);
    k.kd = coefficient(j, path, "kd", k.kd);
    k.ks = coefficient(j, path, "ks", k.ks);
    if (j.contains("shininess"))
      k.shininess = float(ranged(j["shininess"], key(path, "shininess"), limits::kShininess));
    return k;
  }
  // The camera, lights, preferences and shading a level sets, over its parent's.
  SceneView view(const json& j, const std::string& path, const SceneView& parent) const {
    SceneView v = parent;
    if (j.contains("camera")) camera(j["camera"], key(path, "camera"), v.camera);
    if (j.contains("lights")) v.lights = lights(j["lights"], key(path, "lights"));
    if (j.contains("preferences")) preferences(j["preferences"], key(path, "preferences"), v.prefs);
    if (j.contains("shading")) shading(j["shading"], key(path, "shading"), v.shading);
    return v;
  }

  std::optional<TransferFunction> tf(const json& j, const std::string& path) const {
    if (j.is_string()) return read_transfer_function(file(j, path));
    expect(j.is_object() || j.is_array(), j, path, "a transfer function (object) or a file name");
    return parse_transfer_function(j.dump(), where + ": " + path);
  }

  SceneCluster cluster(const json& j, const std::string& path, const SceneView& parent) const {
    keys(j, path,
         {"name", "objects", "probabilities", "materials", "fusion", "camera", "lights",
          "preferences", "shading", "viewport", "grids"});
    SceneCluster c;
    c.path = path;
    if (j.contains("name")) c.name = string(j["name"], key(path, "name"));
    c.view = view(j, path, parent);
    c.own_camera = j.contains("camera");
    if (j.contains("objects")) {
      const json& o = j["objects"];
      const std::string op = key(path, "objects");
      expect(o.is_array(), o, op, "an array of objects");
      for (size_t i = 0; i < o.size(); ++i) {
        const std::string p = at(op, i);
        keys(o[i], p, {"name", "file", "tf", "constant_opacity", "surface", "transform"});
        SceneObject ob;
        if (!o[i].contains("file")) fail(p, "missing key \"file\"");
        ob.file = volume_file(o[i]["file"], key(p, "file"));
        if (o[i].contains("transform")) transform(o[i]["transform"], key(p, "transform"), ob);
        ob.name = o[i].contains("name") ? string(o[i]["name"], key(p, "name"))
                                        : fs::path(ob.file).filename().string();
        if (o[i].contains("tf")) ob.tf = tf(o[i]["tf"], key(p, "tf"));
        if (o[i].contains("constant_opacity")) {
          ob.constant_opacity =
              float(ranged(o[i]["constant_opacity"], key(p, "constant_opacity"), limits::kUnit));
        }
        ob.view = c.view;
        ob.surface = o[i].contains("surface")
                         ? surface(o[i]["surface"], key(p, "surface"), c.view.shading)
                         : shading_surface(c.view.shading);
        c.objects.push_back(std::move(ob));
      }
    }
    if (j.contains("probabilities")) {
      const std::string pp = key(path, "probabilities");
      c.probabilities = file(j["probabilities"], pp, true);
      try {
        c.prob_files = probability_files(c.probabilities);
      } catch (const Error&) {
        fail(pp, "no prob_*.nii[.gz] or fraction_*.nii[.gz] files in \"" +
                     j["probabilities"].get<std::string>() + "\"");
      }
      for (size_t k = 0; k < c.prob_files.size(); ++k) {
        c.materials.push_back(default_material(tissue_of(c.prob_files[k]), int(k)));
        c.surfaces.push_back(shading_surface(c.view.shading));
      }
    }
    if (j.contains("materials")) {
      const json& m = j["materials"];
      const std::string mp = key(path, "materials");
      expect(m.is_object(), m, mp, "an object of tissue names");
      if (c.prob_files.empty()) fail(mp, "materials need \"probabilities\"");
      for (const auto& [name, v] : m.items()) {
        const std::string p = key(mp, name);
        size_t k = 0;
        while (k < c.prob_files.size() && tissue_of(c.prob_files[k]) != name) ++k;
        if (k == c.prob_files.size()) {
          std::string have;
          for (const auto& f : c.prob_files) have += (have.empty() ? "" : ", ") + tissue_of(f);
          fail(p, "no probability file for tissue \"" + name + "\" (have " + have + ")");
        }
        keys(v, p, {"colour", "opacity", "surface"});
        if (v.contains("surface"))
          c.surfaces[k] = surface(v["surface"], key(p, "surface"), c.view.shading);
        if (v.contains("colour")) c.materials[k].colour = rgb(v["colour"], key(p, "colour"));
        if (v.contains("opacity"))
          c.materials[k].opacity = float(ranged(v["opacity"], key(p, "opacity"), limits::kUnit));
      }
    }
    if (j.contains("grids")) grids(j["grids"], key(path, "grids"), c);
    if (!j.contains("fusion")) fail(path, "missing key \"fusion\"");
    fusion(j["fusion"], key(path, "fusion"), c);
    pgf_gradients(j, path, c);
    if (j.contains("viewport")) {
      const std::string vp = key(path, "viewport");
      const json& v = j["viewport"];
      expect(v.is_array() && v.size() == 4, v, vp, "an array [x, y, width, height]");
      Viewport r{integer(v[0], at(vp, 0)), integer(v[1], at(vp, 1)), integer(v[2], at(vp, 2)),
                 integer(v[3], at(vp, 3))};
      if (r.x < 0 || r.y < 0 || r.width < 1 || r.height < 1)
        fail(vp, "needs x, y >= 0 and a positive width and height");
      c.viewport = r;
    }
    return c;
  }

  void fusion(const json& j, const std::string& path, SceneCluster& c) const {
    keys(j, path, {"method", "decision", "weights", "index", "study_tf"});
    if (!j.contains("method")) fail(path, "missing key \"method\"");
    const std::string mp = key(path, "method");
    const std::string m = string(j["method"], mp);
    try {
      c.fusion = parse_fusion(m);
    } catch (const Error&) {
      fail(mp, "unknown method \"" + m + "\" (expected " + fusion_names() + ")");
    }
    const bool materials = is_material_mode(c.fusion);
    const size_t n = materials ? c.prob_files.size() : c.objects.size();
    if (materials && c.prob_files.empty())
      fail(mp, std::string("method ") + fusion_name(c.fusion) + " needs \"probabilities\"");
    if (!materials && c.objects.empty())
      fail(mp, std::string("method ") + fusion_name(c.fusion) + " needs \"objects\"");
    if (j.contains("decision")) decision(j["decision"], key(path, "decision"), int(n), c);
    if (j.contains("weights")) {
      const std::string wp = key(path, "weights");
      const auto w = numbers(j["weights"], wp, n, 0, limits::kWeight);
      c.weights.assign(w.begin(), w.end());
    }
    if (j.contains("index")) {
      const std::string ip = key(path, "index");
      c.fixed_index = integer(j["index"], ip);
      if (c.fixed_index < 0 || size_t(c.fixed_index) >= n)
        fail(ip, "must lie in [0, " + std::to_string(n) + ")");
    }
    if (c.decision == Decision::Fixed && !j.contains("weights") && !j.contains("index"))
      fail(path, "decision fixed needs \"weights\" (MPP) or \"index\" (OPP)");
    if (j.contains("study_tf")) c.study_tf = tf(j["study_tf"], key(path, "study_tf"));
  }

  // P&GF's max and proportional decisions compare the channels' |g|: the gradient of the
  // norm, set by the cluster or inherited from the scene, would make them all equal (the
  // decision always slot 0, or equal weights). Fixed, expression and range decisions may.
  void pgf_gradients(const json& j, const std::string& path, const SceneCluster& c) const {
    if (!c.view.prefs.gradient_of_norm || fusion_info(c.fusion).key != VF_FK_GRAD ||
        (c.decision != Decision::MaxProperty && c.decision != Decision::Proportional))
      return;
    const bool own = j.contains("preferences") && j["preferences"].contains("gradient") &&
                     j["preferences"]["gradient"].contains("of");
    fail(key(path, "fusion.method"), std::string("P&GF fusion's ") + decision_name(c.decision) +
                                         " decision compares per-channel gradient magnitudes; " +
                                         key(own ? path : "", "preferences.gradient.of") +
                                         " \"norm\" gives every channel the same one");
  }

  // "max" / "proportional" / "fixed", {"expression": "..."} or {"ranges": [...], "default": ...}.
  void decision(const json& j, const std::string& dp, int n, SceneCluster& c) const {
    const char* expected =
        "expected max, proportional, fixed, {\"expression\": ...} or {\"ranges\": [...], "
        "\"default\": ...}";
    if (j.is_object()) {
      const unsigned reads = decision_inputs(c.fusion);
      if (reads == 0)
        fail(dp, std::string("method ") + fusion_name(c.fusion) + " takes no decision function");
      if (j.contains("expression")) {
        keys(j, dp, {"expression"});
        const std::string ep = key(dp, "expression");
        const std::string text = string(j["expression"], ep);
        try {
          c.expression = parse_decision_expression(text, n, is_mpp(c.fusion), reads);
        } catch (const DecisionError& e) {
          fail(ep, e.detail());
        }
        c.decision = Decision::Expression;
        return;
      }
      if (j.contains("ranges")) {
        c.ranges = parse_range_table(j.dump(), n, is_mpp(c.fusion), reads, where + ": " + dp);
        c.decision = Decision::Ranges;
        return;
      }
      fail(dp, expected);
    }
    const std::string d = string(j, dp);
    Decision parsed;
    try {
      parsed = parse_decision(d);
    } catch (const Error&) {
      fail(dp, "unknown decision \"" + d + "\" (" + expected + ")");
    }
    if (parsed == Decision::Expression || parsed == Decision::Ranges)
      fail(dp,
           std::string("give the ") + decision_name(parsed) + " as an object (" + expected + ")");
    c.decision = parsed;
  }

  Scene scene(const json& j) const {
    keys(j, "", {"camera", "lights", "preferences", "shading", "output", "clusters"});
    Scene s;
    s.path = where;
    s.view = view(j, "", SceneView{});
    if (j.contains("output")) {
      const json& o = j["output"];
      keys(o, "output", {"size", "file"});
      if (o.contains("size")) {
        const json& z = o["size"];
        expect(z.is_array() && z.size() == 2, z, "output.size", "an array [width, height]");
        s.width = integer(z[0], "output.size[0]");
        s.height = integer(z[1], "output.size[1]");
        if (s.width < 1 || s.height < 1) fail("output.size", "must be positive");
        if (s.width > 16384 || s.height > 16384)
          fail("output.size", std::to_string(s.width) + "x" + std::to_string(s.height) +
                                  " is larger than the 16384 pixels a side the renderer allows");
      }
      if (o.contains("file")) {
        fs::path p(string(o["file"], "output.file"));
        if (p.is_relative() && !base.empty()) p = fs::path(base) / p;
        s.output = p.string();
      }
    }
    if (!j.contains("clusters")) fail("", "missing key \"clusters\"");
    const json& cl = j["clusters"];
    expect(cl.is_array() && !cl.empty(), cl, "clusters", "a non-empty array of clusters");
    for (size_t i = 0; i < cl.size(); ++i) {
      SceneCluster c = cluster(cl[i], at("clusters", i), s.view);
      // In 64 bits: x + width of two large ints would overflow int.
      if (c.viewport && (int64_t(c.viewport->x) + c.viewport->width > s.width ||
                         int64_t(c.viewport->y) + c.viewport->height > s.height))
        fail(c.path + ".viewport", "lies outside the " + std::to_string(s.width) + "x" +
                                       std::to_string(s.height) + " output image");
      s.clusters.push_back(std::move(c));
    }
    return s;
  }
};

}  // namespace

Scene parse_scene(const std::string& text, const std::string& where, const std::string& base_dir) {
  json j;
  try {
    j = json::parse(text);
  } catch (const json::exception& e) {
    const std::string m = e.what();
    throw Error(where + ": invalid JSON: " + m.substr(m.find(']') + 2));
  }
  return Reader{where, base_dir}.scene(j);
}

Scene read_scene(const std::string& path) {
  std::ifstream in(path);
  if (!in) throw Error(path + ": cannot open scene file");
  std::ostringstream s;
  s << in.rdbuf();
  return parse_scene(s.str(), path, fs::path(path).parent_path().string());
}

}  // namespace voxfuse
