// Transfer functions from JSON: voxfuse's own point list and ParaView colour-map presets.
#include <algorithm>
#include <fstream>
#include <nlohmann/json.hpp>
#include <sstream>

#include "voxfuse/errors.hpp"
#include "voxfuse/render.hpp"

namespace voxfuse {
namespace {

using nlohmann::json;

// A flat numeric array of groups of `width` numbers (ParaView's layout).
std::vector<std::vector<float>> groups(const json& a, size_t width, const std::string& where) {
  if (!a.is_array() || a.empty() || a.size() % width)
    throw Error(where + ": expected a flat list of " + std::to_string(width) + "-number groups");
  std::vector<std::vector<float>> out;
  for (size_t i = 0; i < a.size(); i += width) {
    std::vector<float> g;
    for (size_t k = 0; k < width; ++k) g.push_back(a.at(i + k).get<float>());
    out.push_back(g);
  }
  return out;
}

// Piecewise-linear value of column c of sorted groups at x (constant beyond the ends).
float lerp_at(const std::vector<std::vector<float>>& g, size_t c, float x) {
  if (x <= g.front()[0]) return g.front()[c];
  if (x >= g.back()[0]) return g.back()[c];
  size_t i = 1;
  while (g[i][0] < x) ++i;
  const float t = (x - g[i - 1][0]) / std::max(g[i][0] - g[i - 1][0], 1e-30f);
  return g[i - 1][c] + t * (g[i][c] - g[i - 1][c]);
}

TransferFunction from_paraview(const json& j, const std::string& where) {
  const auto rgb = groups(j.at("RGBPoints"), 4, where + ": RGBPoints");
  std::vector<std::vector<float>> op;
  if (j.contains("Points")) op = groups(j.at("Points"), 4, where + ": Points");
  std::vector<float> xs;
  for (const auto& g : rgb) xs.push_back(g[0]);
  for (const auto& g : op) xs.push_back(g[0]);
  std::sort(xs.begin(), xs.end());
  xs.erase(std::unique(xs.begin(), xs.end()), xs.end());
  TransferFunction tf;
  for (float x : xs)
    tf.points.push_back({x,
                         {lerp_at(rgb, 1, x), lerp_at(rgb, 2, x), lerp_at(rgb, 3, x),
                          op.empty() ? 1.0f : lerp_at(op, 1, x)}});
  return tf;
}

}  // namespace

TransferFunction parse_transfer_function(const std::string& text, const std::string& where) {
  try {
    json j = json::parse(text);
    if (j.is_array() && j.size() == 1) j = j[0];  // ParaView writes a list of presets
    if (j.is_object() && j.contains("RGBPoints")) return from_paraview(j, where);
    if (!j.is_object() || !j.contains("points") || !j["points"].is_array())
      throw Error(where +
                  ": expected {\"points\": [[value, r, g, b, a], ...]} or a ParaView "
                  "preset with RGBPoints");
    TransferFunction tf;
    for (size_t i = 0; i < j["points"].size(); ++i) {
      const json& p = j["points"][i];
      if (!p.is_array() || p.size() != 5)
        throw Error(where + ": points[" + std::to_string(i) + "] must be [value, r, g, b, a]");
      tf.points.push_back(
          {p[0].get<float>(),
           {p[1].get<float>(), p[2].get<float>(), p[3].get<float>(), p[4].get<float>()}});
    }
    std::stable_sort(tf.points.begin(), tf.points.end(),
                     [](const auto& a, const auto& b) { return a.value < b.value; });
    if (tf.points.empty()) throw Error(where + ": no points");
    return tf;
  } catch (const json::exception& e) {
    std::string m = e.what();
    throw Error(where + ": " + m.substr(m.find(']') + 2));
  }
}

TransferFunction read_transfer_function(const std::string& path) {
  std::ifstream in(path);
  if (!in) throw Error(path + ": cannot open transfer function");
  std::ostringstream s;
  s << in.rdbuf();
  return parse_transfer_function(s.str(), path);
}

}  // namespace voxfuse
