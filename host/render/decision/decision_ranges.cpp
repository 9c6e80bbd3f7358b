// Range tables (the second paper's Eqs. 6-7): rules of intervals on named inputs, each with
// an index (OPP) or weights (MPP), and a default, read from JSON with JSON-path errors.
#include <cmath>
#include <nlohmann/json.hpp>

#include "voxfuse/decision.hpp"

namespace voxfuse {

namespace {

using nlohmann::json;

// `where` and a JSON path below it: "scene.json: clusters[0].fusion.decision" + ".ranges[0]",
// or, where `where` ends in ':' (a file or an option, no path of its own), "t.json: ranges[0]".
std::string located(const std::string& where, const std::string& path) {
  if (!where.empty() && where.back() == ':')
    return path.empty() ? where.substr(0, where.size() - 1) : where + " " + path;
  return path.empty() ? where : where + "." + path;
}

struct RangeReader {
  std::string where;
  int n;
  bool mpp;
  unsigned allowed;

  [[noreturn]] void fail(const std::string& path, const std::string& msg) const {
    throw Error(located(where, path) + ": " + msg);
  }
  int select(const json& j, const std::string& path) const {
    if (!j.is_number() || std::floor(j.get<double>()) != j.get<double>() || j.get<double>() < 1 ||
        j.get<double>() > n)
      fail(path,
           "expected the 1-based index of an input, 1.." + std::to_string(n) + ", got " + j.dump());
    return j.get<int>() - 1;
  }
  std::vector<float> weights(const json& j, const std::string& path) const {
    if (!j.is_array() || j.size() != size_t(n))
      fail(path, "expected " + std::to_string(n) + " weights, got " + j.dump());
    std::vector<float> w;
    double sum = 0;
    for (size_t i = 0; i < j.size(); ++i) {
      if (!j[i].is_number() || !(j[i].get<double>() >= 0) || !(j[i].get<double>() < 1e30))
        fail(path + "[" + std::to_string(i) + "]", "expected a weight >= 0, got " + j[i].dump());
      w.push_back(j[i].get<float>());
      sum += j[i].get<double>();
    }
    if (!(sum > 0)) fail(path, "the weights sum to zero");
    for (float& x : w) x = float(x / sum);
    return w;
  }
  // One rule's result: "select" (OPP) or "weights" (MPP).
  void result(const json& j, const std::string& path, RangeRule& r) const {
    if (mpp) {
      if (j.contains("select")) fail(path + ".select", "an MPP method needs \"weights\"");
      if (!j.contains("weights")) fail(path, "missing key \"weights\"");
      r.weights = weights(j["weights"], path + ".weights");
    } else {
      if (j.contains("weights")) fail(path + ".weights", "an OPP method needs \"select\"");
      if (!j.contains("select")) fail(path, "missing key \"select\"");
      r.select = select(j["select"], path + ".select");
    }
  }
  float bound(const json& j, const std::string& path, float open) const {
    if (j.is_null()) return open;
    if (!j.is_number() || !std::isfinite(j.get<double>()) || std::fabs(j.get<double>()) > 3.4e38)
      fail(path, "expected a number or null (open end), got " + j.dump());
    return j.get<float>();
  }
  // One interval; `uses` gets the DecisionInputKind bit of its input.
  RangeRule::Term term(const std::string& name, const json& j, const std::string& path,
                       unsigned& uses) const {
    RangeRule::Term t;
    DecisionExpr e;
    try {
      e = parse_decision_expression(name, n, false, allowed);
    } catch (const DecisionError& err) {
      fail(path, err.detail());
    }
    if (e.nodes.size() != 1 || e.nodes[0].op != DecisionExpr::Var)
      fail(path, "expected an input name such as p1, g1, m1 or a1");
    t.kind = e.nodes[0].kind;
    uses |= e.uses;
    t.slot = e.nodes[0].slot;
    if (j.is_number()) {
      t.lo = t.hi = bound(j, path, 0);
    } else {
      if (!j.is_array() || j.size() != 2)
        fail(path, "expected an interval [lo, hi] (null: open) or one number, got " + j.dump());
      t.lo = bound(j[0], path + "[0]", -HUGE_VALF);
      t.hi = bound(j[1], path + "[1]", HUGE_VALF);
      if (t.lo > t.hi) fail(path, "empty interval " + j.dump() + " (lo > hi)");
    }
    return t;
  }

  RangeTable table(const json& j) const {
    if (!j.is_object()) fail("", "expected an object {\"ranges\": [...], \"default\": ...}");
    for (const auto& [k, v] : j.items()) {
      (void)v;
      if (k != "ranges" && k != "default") fail(k, "unknown key (expected one of ranges, default)");
    }
    RangeTable t;
    t.inputs = n;
    t.mpp = mpp;
    if (!j.contains("ranges")) fail("", "missing key \"ranges\"");
    if (!j.contains("default"))
      fail("", std::string("missing key \"default\" (") +
                   (mpp ? "the weights" : "the 1-based index") + " when no rule matches)");
    const json& r = j["ranges"];
    if (!r.is_array()) fail("ranges", "expected an array of rules, got " + r.dump());
    if (r.size() > size_t(kRangeMaxRules))
      fail("ranges",
           "at most " + std::to_string(kRangeMaxRules) + " rules, got " + std::to_string(r.size()));
    for (size_t i = 0; i < r.size(); ++i) {
      const std::string p = "ranges[" + std::to_string(i) + "]";
      if (!r[i].is_object()) fail(p, "expected a rule {\"when\": {...}, ...}, got " + r[i].dump());
      for (const auto& [k, v] : r[i].items()) {
        (void)v;
        if (k != "when" && k != "select" && k != "weights")
          fail(p + "." + k, "unknown key (expected one of when, select, weights)");
      }
      RangeRule rule;
      if (!r[i].contains("when")) fail(p, "missing key \"when\"");
      const json& w = r[i]["when"];
      if (!w.is_object() || w.empty())
        fail(p + ".when", "expected an object of intervals such as {\"p1\": [0.3, null]}");
      if (w.size() > size_t(kRangeMaxTerms))
        fail(p + ".when", "at most " + std::to_string(kRangeMaxTerms) + " intervals per rule");
      for (const auto& [k, v] : w.items()) {
        rule.when.push_back(term(k, v, p + ".when." + k, t.uses));
      }
      result(r[i], p, rule);
      t.rules.push_back(std::move(rule));
    }
    if (mpp)
      t.fallback.weights = weights(j["default"], "default");
    else
      t.fallback.select = select(j["default"], "default");
    return t;
  }
};

}  // namespace

RangeTable parse_range_table(const std::string& json_text, int n_inputs, bool mpp, unsigned allowed,
                             const std::string& where) {
  if (n_inputs < 1 || n_inputs > kRangeMaxTerms)
    throw Error(located(where, "") + ": a range table needs 1 to 8 inputs, got " +
                std::to_string(n_inputs));
  json j;
  try {
    j = json::parse(json_text);
  } catch (const json::exception& e) {
    const std::string m = e.what();
    throw Error(located(where, "") + ": invalid JSON: " + m.substr(m.find(']') + 2));
  }
  return RangeReader{where, n_inputs, mpp, allowed}.table(j);
}

}  // namespace voxfuse
