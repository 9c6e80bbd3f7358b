// Decision functions of the fusion methods: the expression parser's checks (each error with
// its column), the emitted OpenCL against the reference's interpretation on random inputs,
// range tables, and device-vs-reference renders with both kinds; scene and CLI forms.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <random>

#include "common/decision.h"
#include "decision_eval_source.hpp"
#include "render/raycast/raycast_setup.hpp"
#include "render_test_util.hpp"
#include "test_util.hpp"
#include "voxfuse/decision.hpp"
#include "voxfuse/errors.hpp"
#include "voxfuse/program_cache.hpp"
#include "voxfuse/render.hpp"
#include "voxfuse/scene.hpp"

using namespace voxfuse;
using voxfuse::test::expect_close;
using voxfuse::test::grid_of;
using voxfuse::test::max_diff;
using voxfuse::test::small_view;

namespace {

// The column and message of the DecisionError parse throws; column -1 when it parses.
struct Failure {
  int column = -1;
  std::string message;
};
Failure failure(const std::string& text, int n = 3, bool mpp = false,
                unsigned allowed = kDecisionAll) {
  try {
    parse_decision_expression(text, n, mpp, allowed);
  } catch (const DecisionError& e) {
    return {e.column(), e.what()};
  }
  return {};
}

bool has(const std::string& s, const std::string& part) {
  return s.find(part) != std::string::npos;
}

const char* const kNames[] = {"p", "g", "m", "a", "red", "green", "blue"};

// A random well-formed expression over n inputs (all kinds), depth-limited.
std::string random_expr(std::mt19937& rng, int n, int depth) {
  auto pick = [&](int k) { return int(rng() % unsigned(k)); };
  if (depth <= 0 || pick(4) == 0) {
    switch (pick(3)) {
      case 0: {
        const char* nums[] = {"0", "1", "2", "0.5", "3.25", "1e-3", "40", ".75", "2.5e1"};
        return nums[pick(9)];
      }
      default:
        return std::string(kNames[pick(7)]) + std::to_string(1 + pick(n));
    }
  }
  const std::string a = random_expr(rng, n, depth - 1), b = random_expr(rng, n, depth - 1);
  switch (pick(16)) {
    case 0:
      return a + " + " + b;
    case 1:
      return a + " - " + b;
    case 2:
      return a + " * " + b;
    case 3:
      return "(" + a + ") / (" + b + ")";
    case 4:
      return "(" + a + " < " + b + ")";
    case 5:
      return "(" + a + " >= " + b + ")";
    case 6:
      return "(" + a + " == " + b + ")";
    case 7:
      return "(" + a + " != " + b + " || " + b + " <= " + a + ")";
    case 8:
      return "(" + a + " && !" + b + ")";
    case 9:
      return "(" + a + " ? " + b + " : " + random_expr(rng, n, depth - 1) + ")";
    case 10:
      return "min(" + a + ", " + b + ")";
    case 11:
      return "max(" + a + ", " + b + ")";
    case 12:
      return "abs(" + a + " - " + b + ")";
    case 13:
      return "clamp(" + a + ", 0.25, " + b + ")";
    case 14:
      return "-(" + a + ")";
    default:
      return "(" + a + " > " + b + ")";
  }
}

// Inputs with the awkward values: ties, zeros, negatives, NaN, infinities, halves.
float random_input(std::mt19937& rng) {
  const float special[] = {0.0f, -0.0f, 1.0f, 0.5f, 1.5f, 2.5f, -1.0f, NAN, INFINITY, -INFINITY};
  if (rng() % 5 == 0) return special[rng() % 10];
  return std::uniform_real_distribution<float>(-2.0f, 4.0f)(rng);
}

bool same(float a, float b) {
  return (std::isnan(a) && std::isnan(b)) || a == b;
}

// Runs tests/kernels/decision_eval.cl with e's emitted code on `in` (7n floats per item).
std::vector<float> device_eval(Device& device, const DecisionExpr& e,
                               const std::vector<float>& in) {
  const int n = e.inputs, count = int(in.size() / (7 * n));
  const std::string src = emit_decision_opencl(e) + test::decision_eval_source();
  cl::Program prog =
      device.programs().get_source("decision_eval.cl", src, "-D VF_N=" + std::to_string(n));
  cl::Kernel k(prog, "decision_eval");
  std::vector<float> out(size_t(count) * 2 * n);
  cl::Buffer bin = device.buffer(CL_MEM_READ_ONLY | CL_MEM_COPY_HOST_PTR, in.size() * 4, "in",
                                 const_cast<float*>(in.data()));
  cl::Buffer bout = device.buffer(CL_MEM_WRITE_ONLY, out.size() * 4, "out");
  k.setArg(0, bin);
  k.setArg(1, bout);
  k.setArg(2, count);
  device.queue().enqueueNDRangeKernel(k, cl::NullRange, cl::NDRange(count));
  device.queue().enqueueReadBuffer(bout, CL_TRUE, 0, out.size() * 4, out.data());
  return out;
}

// Three channels: overlapping smooth blobs with a label-like third channel (values 0..3).
struct Blobs {
  Grid grid;
  std::vector<float> planar;
};
Blobs blobs() {
  Blobs s{grid_of({20, 18, 14}, {1.0, 1.2, 1.5}), {}};
  s.planar.resize(s.grid.voxels() * 3);
  for (int k = 0; k < 3; ++k)
    for (int z = 0; z < 14; ++z)
      for (int y = 0; y < 18; ++y)
        for (int x = 0; x < 20; ++x) {
          const double dx = x - (6 + 4.0 * k), dy = y - (7 + 2.0 * k), dz = z - 7;
          const double r = std::sqrt(dx * dx + dy * dy + dz * dz);
          double v = std::clamp(5.5 - r, 0.0, 1.0) * (0.6 + 0.4 * std::sin(0.5 * x + k));
          if (k == 2) v = std::floor(std::clamp(6.5 - r, 0.0, 3.0));  // labels 0..3
          s.planar[k * s.grid.voxels() + s.grid.index(x, y, z)] = float(v);
        }
  return s;
}

RenderSettings blob_settings() {
  RenderSettings st = small_view();
  const std::array<float, 3> hue[3] = {{1, 0.3f, 0.1f}, {0.2f, 1, 0.3f}, {0.3f, 0.4f, 1}};
  for (int k = 0; k < 2; ++k)
    st.tfs.push_back({{{0.1f, {0, 0, 0, 0}},
                       {0.6f, {hue[k][0], hue[k][1], hue[k][2], 0.4f}},
                       {1.0f, {1, 1, 1, 0.8f}}}});
  st.tfs.push_back({{{0.5f, {0, 0, 0, 0}}, {3.0f, {hue[2][0], hue[2][1], hue[2][2], 0.6f}}}});
  st.study_tf = {{{0.0f, {0, 0, 0, 0}}, {0.8f, {1, 0.8f, 0.5f, 0.6f}}}};
  return st;
}

// Image difference, max over channels.
}  // namespace

TEST(Decision, ParserAcceptsTheGrammar) {
  const DecisionExpr e = parse_decision_expression("p2 > 0.3 && g1 < 40 ? 2 : 1", 3, false);
  ASSERT_EQ(e.roots.size(), 1u);
  EXPECT_EQ(e.uses, unsigned(kDecisionP | kDecisionG));
  const float p[3] = {0, 0.5f, 0}, g[3] = {10, 0, 0}, a[3] = {0, 0, 0}, c[12] = {0};
  float v;
  eval_decision_expression(e, p, g, a, c, &v);
  EXPECT_EQ(v, 2.0f);
  const float g2[3] = {50, 0, 0};
  eval_decision_expression(e, p, g2, a, c, &v);
  EXPECT_EQ(v, 1.0f);
  // Precedence: * over +, comparisons over &&, && over ||, ?: right-associative.
  auto value = [](const std::string& t) {
    const DecisionExpr x = parse_decision_expression(t, 2, false);
    const float p[2] = {1, 2}, g[2] = {3, 4}, a[2] = {0.25f, 0.5f};
    const float c[8] = {0.1f, 0.2f, 0.3f, 0.25f, 0.7f, 0.8f, 0.9f, 0.5f};
    float v;
    eval_decision_expression(x, p, g, a, c, &v);
    return v;
  };
  EXPECT_EQ(value("1 + p2 * 0.5 > 1.5 ? 2 : 1"), 2.0f);  // 1 + 1 > 1.5
  EXPECT_EQ(value("0 > 1 ? 1 : p1 > 0 ? 2 : 1"), 2.0f);  // a ? b : (c ? d : e)
  EXPECT_EQ(value("1 || 0 && 0 ? 2 : 1"), 2.0f);         // 1 || (0 && 0)
  EXPECT_EQ(value("!(p1 < p2) ? 1 : 2"), 2.0f);
  EXPECT_EQ(value("min(g1, g2) == 3 && max(a1, a2) == 0.5 ? 2 : 1"), 2.0f);
  EXPECT_EQ(value("clamp(-5 * p2, 1, 2)"), 1.0f);
  EXPECT_EQ(value("abs(p1 - g2) - 1 == 2 ? 2 : 1"), 2.0f);
  EXPECT_EQ(value("m2 == 2 && m1 != 2 ? 2 : 1"), 2.0f);  // labels: values rounded
  EXPECT_EQ(value("p2 / 4 + .5e1 - 5"), 0.5f);
  EXPECT_EQ(value("red2 == 0.7 && green1 == 0.2 && blue2 == 0.9 ? 2 : 1"), 2.0f);
  // MPP: one weight expression per input, comma separated.
  const DecisionExpr w = parse_decision_expression("p1, 1 - p1, max(p1, p2)", 3, true);
  EXPECT_EQ(w.roots.size(), 3u);
  EXPECT_TRUE(w.mpp);
}

TEST(Decision, ParserErrorsNameTheColumn) {
  struct Case {
    std::string text;
    int column;
    const char* says;
  };
  const Case cases[] = {
      {"p2 > 0.3 && q1 < 40 ? 2 : 1", 13, "unknown name \"q1\""},
      {"p4 > 0 ? 2 : 1", 1, "names input 4 but there are 3 inputs"},
      {"p0 > 1 ? 2 : 1", 1, "names input 0"},
      {"p1 > 0.3 # 2", 10, "unexpected character \"#\""},
      {"p1 & p2 ? 1 : 2", 4, "did you mean \"&&\""},
      {"p1 = 2 ? 1 : 2", 4, "did you mean \"==\""},
      {"1.2.3", 4, "malformed number"},
      {"2e ? 1 : 2", 2, "exponent needs digits"},
      {"3x", 2, "malformed number"},
      {"(p1 > 1 ? 2 : 1", 16, "expected \")\" to close the \"(\" at column 1"},
      {"p1 > 1 ? 2", 11, "expected \":\""},
      {"p1 > ", 6, "unexpected end"},
      {"", 1, "empty expression"},
      {"p1 p2", 4, "unexpected \"p2\""},
      {"sqrt(p1)", 1, "unknown name \"sqrt\""},
      {"min(p1) > 0 ? 1 : 2", 7, "min takes 2 arguments, got 1"},
      {"clamp(p1, 0, 1, 2)", 17, "clamp takes 3 arguments"},
      {"abs p1", 5, "expected \"(\" after abs"},
      {"p1 < p2 < p3 ? 1 : 2", 9, "comparisons do not chain"},
      {"p1 > p2 ? 0 : 1", 11, "index 0 is not one of 1..3"},
      {"p1 > p2 ? 2 : 4", 15, "index 4 is not one of 1..3"},
      {"p1 > p2 ? 1.5 : 2", 11, "index 1.5 is not one of 1..3"},
      {"p1, p2", 3, "an OPP decision is one expression"},
      {"1e39 > p1 ? 1 : 2", 1, "out of range"},
  };
  for (const Case& c : cases) {
    SCOPED_TRACE(c.text);
    const Failure f = failure(c.text);
    EXPECT_EQ(f.column, c.column) << f.message;
    EXPECT_TRUE(has(f.message, c.says)) << f.message;
    EXPECT_TRUE(has(f.message, "decision: ")) << f.message;
    EXPECT_TRUE(has(f.message, "\"" + c.text + "\"")) << "the message shows the text";
    EXPECT_EQ(f.message.find('\n'), std::string::npos) << "one line";
  }
  // MPP needs n weights; the inputs a method cannot read are refused where they stand.
  const Failure mpp = failure("p1, p2", 3, true);
  EXPECT_EQ(mpp.column, 7);
  EXPECT_TRUE(has(mpp.message, "expected 3 comma-separated weight expressions, got 2"));
  const Failure more = failure("p1, p2, p3, p1", 3, true);
  EXPECT_EQ(more.column, 11);
  EXPECT_TRUE(has(more.message, "expected 3 comma-separated weight expressions, got more"));
  const Failure g = failure("p1 > 0 && g2 > 1 ? 1 : 2", 3, false, decision_inputs(Fusion::PF_OPP));
  EXPECT_EQ(g.column, 11);
  EXPECT_TRUE(has(g.message, "does not read gradient magnitudes (it reads p, m)")) << g.message;
  const Failure a = failure("a1 > 0 ? 1 : 2", 3, false, decision_inputs(Fusion::PGF_OPP));
  EXPECT_EQ(a.column, 1);
  EXPECT_TRUE(has(a.message, "does not read opacities (it reads p, g, m)")) << a.message;
  const Failure c =
      failure("p1 > 0 || red3 > 0.5 ? 1 : 2", 3, false, decision_inputs(Fusion::PGF_OPP));
  EXPECT_EQ(c.column, 11);
  EXPECT_TRUE(has(c.message, "\"red3\": this method's decision does not read colours"))
      << c.message;
  EXPECT_TRUE(has(failure("redd1", 3).message, "unknown name \"redd1\""));
  EXPECT_TRUE(has(failure("q1", 3, false, decision_inputs(Fusion::PF_OPP)).message,
                  "(inputs are p1..p3, m1..m3; functions min, max, abs, clamp)"));
  EXPECT_EQ(
      failure("a1 > 0.5 && m3 == 2 ? 1 : 2", 3, false, decision_inputs(Fusion::MF_OPP)).column, -1);
}

TEST(Decision, ParserSurvivesHostileInput) {
  // Deep nesting, long chains, huge text and random bytes: an error, never a crash or a
  // runaway recursion.
  EXPECT_TRUE(
      has(failure(std::string(5000, '(') + "1" + std::string(5000, ')')).message, "longer than"));
  EXPECT_TRUE(has(failure(std::string(2000, '(') + "1" + std::string(2000, ')')).message,
                  "nested deeper than 48"));
  EXPECT_TRUE(has(failure(std::string(1000, '-') + "1").message, "nested deeper"));
  std::string chain = "1";
  for (int i = 0; i < 60; ++i) chain += "+1";
  EXPECT_TRUE(has(failure(chain).message, "nested deeper"));  // a left-deep tree of 60
  std::string many = "min(1, 1)";
  for (int i = 0; i < 400; ++i) many = "max(" + many + ", min(1, 1))";
  EXPECT_NE(failure(many).column, -1);
  // Messages stay short whatever the input holds.
  EXPECT_LT(failure(std::string(3000, 'p')).message.size(), 400u);
  EXPECT_LT(failure("p1 " + std::string(3000, 'x')).message.size(), 400u);
  EXPECT_LT(failure(std::string(3000, '9') + "x").message.size(), 400u);
  std::mt19937 rng(7);
  const std::string alphabet = "pgma0123456789.e+-*/<>=!&|?:(), minaxbsclp\t\x01\xff";
  int parsed = 0;
  for (int i = 0; i < 20000; ++i) {
    std::string t;
    const int len = int(rng() % 40);
    for (int k = 0; k < len; ++k) t += alphabet[rng() % alphabet.size()];
    if (i % 2) t = random_expr(rng, 3, 3).substr(0, rng() % 40);  // truncated valid ones
    try {
      const DecisionExpr e = parse_decision_expression(t, 3, i % 3 == 0);
      EXPECT_FALSE(emit_decision_opencl(e).empty());
      ++parsed;
    } catch (const DecisionError& e) {
      ASSERT_GE(e.column(), 0);
      ASSERT_LE(e.column(), int(t.size()) + 1) << t;
    }
  }
  EXPECT_GT(parsed, 100) << "some of the random texts are expressions";
}

TEST(Decision, EmittedCodeEqualsTheReferenceOnRandomInputs) {
  auto device = Device::open();
  std::mt19937 rng(11);
  const int n = 3, items = 512;
  int exprs = 0;
  size_t nan_items = 0;
  for (int trial = 0; trial < 32; ++trial) {
    const bool mpp = trial % 4 == 3;
    std::string text = random_expr(rng, n, 4);
    if (mpp) text += ", " + random_expr(rng, n, 3) + ", " + random_expr(rng, n, 2);
    DecisionExpr e;
    try {
      e = parse_decision_expression(text, n, mpp);
    } catch (const DecisionError&) {
      continue;  // e.g. a constant OPP result outside 1..n
    }
    ++exprs;
    std::vector<float> in(size_t(items) * 7 * n);
    for (float& x : in) x = random_input(rng);
    const std::vector<float> dev = device_eval(*device, e, in);
    for (int i = 0; i < items; ++i) {
      const float *p = &in[size_t(i) * 7 * n], *g = p + n, *a = p + 2 * n, *c = p + 3 * n;
      float raw[8] = {0}, fin[8] = {0};
      eval_decision_expression(e, p, g, a, c, raw);
      if (mpp) {
        std::memcpy(fin, raw, sizeof fin);
        vf_x_weights(p, n, fin);
      } else {
        fin[0] = float(vf_x_index(raw[0], n));
        nan_items += std::isnan(raw[0]);
      }
      const float* d = &dev[size_t(i) * 2 * n];
      for (int k = 0; k < (mpp ? n : 1); ++k) {
        ASSERT_TRUE(same(d[k], raw[k]))
            << text << " item " << i << ": device " << d[k] << " reference " << raw[k];
        ASSERT_TRUE(same(d[n + k], fin[k])) << text << " item " << i;
        ASSERT_FALSE(std::isnan(fin[k])) << "the decision is never NaN";
      }
    }
  }
  EXPECT_GE(exprs, 20);
  EXPECT_GT(nan_items, 0u) << "NaN values were exercised";
}

TEST(Decision, NanAndOutOfRangeResultsPickDefinedDecisions) {
  EXPECT_EQ(vf_x_index(NAN, 3), 0);
  EXPECT_EQ(vf_x_index(-INFINITY, 3), 0);
  EXPECT_EQ(vf_x_index(INFINITY, 3), 2);
  EXPECT_EQ(vf_x_index(2.4f, 3), 1);
  EXPECT_EQ(vf_x_index(2.5f, 3), 2);
  EXPECT_EQ(vf_x_index(7, 3), 2);
  // A NaN condition takes the else branch; NaN weights count as 0.
  EXPECT_EQ(vf_x_sel(NAN, 1, 2), 2.0f);
  const float x[3] = {0.1f, 0.7f, 0.2f};
  float w[3] = {NAN, -1, 3};
  vf_x_weights(x, 3, w);
  EXPECT_EQ(w[0], 0.0f);
  EXPECT_EQ(w[1], 0.0f);
  EXPECT_EQ(w[2], 1.0f);
  float z[3] = {0, -2, NAN};  // nothing positive: max-property on x
  vf_x_weights(x, 3, z);
  EXPECT_EQ(z[1], 1.0f);
  EXPECT_EQ(z[0] + z[2], 0.0f);
  float big[3] = {INFINITY, 1, 1};  // the sum overflows: max-property too
  vf_x_weights(x, 3, big);
  EXPECT_EQ(big[1], 1.0f);
}

TEST(Decision, RangeTablesParseWithJsonPathErrors) {
  const RangeTable t = parse_range_table(
      R"({"ranges": [{"when": {"p2": [0.3, null], "g1": [null, 40]}, "select": 2},
                     {"when": {"m3": 2}, "select": 3}], "default": 1})",
      3, false, kDecisionAll, "t.json");
  ASSERT_EQ(t.rules.size(), 2u);
  EXPECT_EQ(t.rules[0].select, 1);  // 0-based inside
  EXPECT_EQ(t.rules[0].when.size(), 2u);
  EXPECT_EQ(t.rules[1].when[0].lo, 2.0f);
  EXPECT_EQ(t.rules[1].when[0].hi, 2.0f);
  EXPECT_EQ(t.fallback.select, 0);
  const RangeTable w = parse_range_table(
      R"({"ranges": [{"when": {"a1": [0.5, 1]}, "weights": [3, 1, 0]}], "default": [1, 1, 2]})", 3,
      true, kDecisionAll, "w");
  EXPECT_FLOAT_EQ(w.rules[0].weights[0], 0.75f);
  EXPECT_FLOAT_EQ(w.fallback.weights[2], 0.5f);
  auto error = [](const std::string& json, bool mpp = false, unsigned allowed = kDecisionAll) {
    return test::error_of(
        [&] { parse_range_table(json, 3, mpp, allowed, "s.json: fusion.decision"); });
  };
  EXPECT_TRUE(has(error(R"({"ranges": [{"when": {"q1": [0, 1]}, "select": 1}], "default": 1})"),
                  "s.json: fusion.decision.ranges[0].when.q1: column 1: unknown name \"q1\""));
  EXPECT_TRUE(has(error(R"({"ranges": [{"when": {"g1": [0, 1]}, "select": 1}], "default": 1})",
                        false, decision_inputs(Fusion::PF_OPP)),
                  "ranges[0].when.g1: column 1: \"g1\": this method's decision does not read "
                  "gradient magnitudes"));
  EXPECT_TRUE(has(error(R"({"ranges": [{"when": {"p1": [2, 1]}, "select": 1}], "default": 1})"),
                  "ranges[0].when.p1: empty interval"));
  EXPECT_TRUE(has(error(R"({"ranges": [{"when": {"p1": [0, 1]}, "select": 4}], "default": 1})"),
                  "ranges[0].select: expected the 1-based index of an input, 1..3, got 4"));
  EXPECT_TRUE(has(error(R"({"ranges": [], "default": 0})"), "fusion.decision.default: expected"));
  EXPECT_TRUE(has(error(R"({"ranges": []})"), "missing key \"default\""));
  EXPECT_TRUE(has(error(R"({"ranges": [{"when": {}, "select": 1}], "default": 1})"),
                  "ranges[0].when: expected an object of intervals"));
  EXPECT_TRUE(has(error(R"({"ranges": [{"when": {"p1": 1}, "weights": [1, 0, 0]}], "default": 1})"),
                  "ranges[0].weights: an OPP method needs \"select\""));
  EXPECT_TRUE(
      has(error(R"({"ranges": [{"when": {"p1": 1}, "weights": [0, 0, 0]}], "default": [1, 1, 1]})",
                true),
          "ranges[0].weights: the weights sum to zero"));
  EXPECT_TRUE(has(error(R"({"ranges": [{"when": {"p1": "x"}, "select": 1}], "default": 1})"),
                  "ranges[0].when.p1: expected an interval"));
  EXPECT_TRUE(
      has(error(R"({"ranges": [], "default": 1, "extra": 2})"), "decision.extra: unknown key"));
  std::string many = R"({"ranges": [)";
  for (int i = 0; i < 17; ++i)
    many += std::string(i ? "," : "") + R"({"when": {"p1": 1}, "select": 1})";
  EXPECT_TRUE(has(error(many + R"(], "default": 1})"), "at most 16 rules, got 17"));
  EXPECT_TRUE(has(error("{bad"), "s.json: fusion.decision: invalid JSON"));
}

TEST(Decision, RangeRowTakesTheFirstMatchingRule) {
  const Grid g = grid_of({4, 4, 4}, {1, 1, 1});
  RenderSettings st = blob_settings();
  st.fusion = Fusion::PGF_OPP;
  st.decision = Decision::Ranges;
  st.ranges = parse_range_table(
      R"({"ranges": [{"when": {"p2": [0.3, null], "g1": [null, 40]}, "select": 2},
                     {"when": {"m3": 2, "p1": [0, 1]}, "select": 3}], "default": 1})",
      3, false, decision_inputs(st.fusion), "t");
  const auto s = render_detail::make_setup(g, 3, st);
  EXPECT_NE(s.options.find("-D VF_RANGE_RULES=2 -D VF_RANGE_TERMS=2"), std::string::npos)
      << s.options;
  auto row = [&](std::array<float, 3> p, std::array<float, 3> gm) {
    const float a[3] = {0, 0, 0}, c[12] = {0};
    return vf_range_row(&s.params, p.data(), gm.data(), a, c, 2, 2);
  };
  EXPECT_EQ(row({0, 0.5f, 0}, {10, 0, 0}), 0);
  EXPECT_EQ(row({0, 0.5f, 2.2f}, {50, 0, 0}), 1);     // rule 1 fails on g1, rule 2 holds
  EXPECT_EQ(row({0, 0.5f, 2.6f}, {50, 0, 0}), 2);     // m3 = 3: the default row
  EXPECT_EQ(row({NAN, 0.5f, 2.0f}, {NAN, 0, 0}), 2);  // NaN lies in no interval
  EXPECT_EQ(s.params.range_out[0][0], 1.0f);
  EXPECT_EQ(s.params.range_out[1][0], 2.0f);
  EXPECT_EQ(s.params.range_out[2][0], 0.0f);
}

TEST(Decision, SetupRefusesMismatchedDecisions) {
  const Grid g = grid_of({4, 4, 4}, {1, 1, 1});
  RenderSettings st = blob_settings();
  st.fusion = Fusion::PF_OPP;
  st.decision = Decision::Expression;
  EXPECT_TRUE(has(test::error_of([&] { render_detail::make_setup(g, 3, st); }), "is missing"));
  st.expression = parse_decision_expression("g1 > 0 ? 2 : 1", 3, false);  // parsed for all kinds
  EXPECT_TRUE(has(test::error_of([&] { render_detail::make_setup(g, 3, st); }),
                  "reads g but PF-OPP's decision reads p, m"));
  st.expression = parse_decision_expression("p1, p2, p3", 3, true);
  EXPECT_TRUE(has(test::error_of([&] { render_detail::make_setup(g, 3, st); }),
                  "is MPP but PF-OPP is OPP"));
  st.fusion = Fusion::PF_MPP;
  st.expression = parse_decision_expression("p1, p2", 2, true);
  EXPECT_TRUE(has(test::error_of([&] { render_detail::make_setup(g, 3, st); }),
                  "is for 2 inputs, the study has 3"));
  st.fusion = Fusion::Composed;
  st.materials.assign(3, {{1, 1, 1}, 0.5f});
  EXPECT_TRUE(has(test::error_of([&] { render_detail::make_setup(g, 3, st); }),
                  "composed takes no decision"));
}

TEST(Decision, DeviceMatchesReferenceForExpressionsAndRangeTables) {
  const Blobs sc = blobs();
  auto device = Device::open();
  VolumeRenderer r(device, sc.grid, sc.planar, 3);
  struct Case {
    Fusion fusion;
    const char* expr;
    const char* ranges;
  };
  const Case cases[] = {
      {Fusion::PF_OPP, "p2 > 0.3 && p1 < 0.5 ? 2 : (m3 >= 2 ? 3 : 1)",
       R"({"ranges": [{"when": {"p2": [0.3, null], "p1": [null, 0.5]}, "select": 2},
                      {"when": {"m3": [2, null]}, "select": 3}], "default": 1})"},
      {Fusion::PGF_OPP, "g1 > 0.2 && p1 > 0.2 ? 1 : (g2 > g3 ? 2 : 3)",
       R"({"ranges": [{"when": {"g1": [0.2, null], "p1": [0.2, null]}, "select": 1},
                      {"when": {"g3": [null, 0.1]}, "select": 2}], "default": 3})"},
      {Fusion::MF_OPP, "a3 > 0.3 ? 3 : (a1 >= a2 ? 1 : 2)",
       R"({"ranges": [{"when": {"a3": [0.3, null]}, "select": 3},
                      {"when": {"a2": [0.1, 0.5], "m3": [null, 1]}, "select": 2}], "default": 1})"},
      {Fusion::MF_MPP, "a1, 0.5 * a2, m3 >= 2 ? a3 : 0",
       R"({"ranges": [{"when": {"a1": [0.2, null]}, "weights": [2, 1, 0]},
                      {"when": {"m3": 3}, "weights": [0, 1, 1]}], "default": [1, 1, 1]})"},
      {Fusion::PF_MPP, "p1 * p1, p2, 0.25 * m3",
       R"({"ranges": [{"when": {"p1": [0.4, null]}, "weights": [1, 0, 0]}],
           "default": [0, 1, 1]})"},
      {Fusion::CF_OPP, "a1 > a2 + 0.1 ? 1 : (blue3 > red2 ? 3 : 2)",
       R"({"ranges": [{"when": {"a3": [0.2, null], "blue3": [0.3, null]}, "select": 3}],
           "default": 2})"},
      {Fusion::SF_MPP, "a1, green2, blue3 * a3",
       R"({"ranges": [{"when": {"red1": [0.5, null]}, "weights": [1, 0, 1]}],
           "default": [0, 1, 1]})"},
  };
  for (const Case& c : cases)
    for (int kind = 0; kind < 2; ++kind) {
      RenderSettings st = blob_settings();
      st.fusion = c.fusion;
      st.shading = kind == 0;
      const unsigned reads = decision_inputs(c.fusion);
      if (kind == 0) {
        st.decision = Decision::Expression;
        st.expression = parse_decision_expression(c.expr, 3, is_mpp(c.fusion), reads);
      } else {
        st.decision = Decision::Ranges;
        st.ranges = parse_range_table(c.ranges, 3, is_mpp(c.fusion), reads, "case");
      }
      SCOPED_TRACE(std::string(fusion_name(c.fusion)) + (kind ? " ranges" : " expression"));
      const Image dev = r.render(st), ref = render_reference(sc.grid, sc.planar, 3, st);
      expect_close(dev, ref);
      // The decision changes the picture (not a max-property image by accident).
      RenderSettings mx = st;
      mx.decision = Decision::MaxProperty;
      EXPECT_GT(max_diff(dev, r.render(mx)), 0.05);
    }
}

TEST(Decision, TwoExpressionsBuildTwoCachedPrograms) {
  const Blobs sc = blobs();
  auto device = Device::open();
  VolumeRenderer r(device, sc.grid, sc.planar, 3);
  RenderSettings a = blob_settings(), b = blob_settings();
  a.fusion = b.fusion = Fusion::PF_OPP;
  a.decision = b.decision = Decision::Expression;
  a.expression = parse_decision_expression("p1 > 0.5 ? 1 : 2", 3, false);
  b.expression = parse_decision_expression("p1 > 0.25 ? 1 : 2", 3, false);
  const auto sa = render_detail::make_setup(sc.grid, 3, a),
             sb = render_detail::make_setup(sc.grid, 3, b);
  EXPECT_EQ(sa.options, sb.options);
  ProgramCache& cache = device->programs();
  EXPECT_NE(cache.entry_path(render_detail::raycast_source(sa), sa.options),
            cache.entry_path(render_detail::raycast_source(sb), sb.options));
  const Image ia = r.render(a);
  const Image ib = r.render(b);
  EXPECT_NE(cache.last_source(), ProgramSource::Memory) << "b is a program of its own";
  r.render(a);
  EXPECT_EQ(cache.last_source(), ProgramSource::Memory) << "a's program is reused";
  EXPECT_GT(max_diff(ia, ib), 0.01) << "the two thresholds render differently";
  // A range table edited without changing its rule or interval counts keeps its program.
  RenderSettings t = a;
  t.decision = Decision::Ranges;
  t.ranges = parse_range_table(R"({"ranges": [{"when": {"p1": [0.5, null]}, "select": 1}],
                                   "default": 2})",
                               3, false, kDecisionAll, "t");
  const Image ta = r.render(t);
  t.ranges.rules[0].when[0].lo = 0.25f;
  const Image tb = r.render(t);
  EXPECT_EQ(cache.last_source(), ProgramSource::Memory) << "only the parameters changed";
  EXPECT_GT(max_diff(ta, tb), 0.01);
  EXPECT_EQ(max_diff(ta, ia), 0.0) << "the table and the expression agree";
  EXPECT_EQ(max_diff(tb, ib), 0.0);
}

TEST(Decision, MaxPropertyAsAnExpressionRendersTheSameImage) {
  const Blobs sc = blobs();
  auto device = Device::open();
  VolumeRenderer r(device, sc.grid, sc.planar, 3);
  // vf_argmax keeps the lowest index on ties, and so does this expression.
  const struct {
    Fusion fusion;
    const char* expr;
  } cases[] = {{Fusion::PF_OPP, "p1 >= p2 && p1 >= p3 ? 1 : (p2 >= p3 ? 2 : 3)"},
               {Fusion::PGF_OPP, "g1 >= g2 && g1 >= g3 ? 1 : (g2 >= g3 ? 2 : 3)"},
               {Fusion::MF_OPP, "a1 >= a2 && a1 >= a3 ? 1 : (a2 >= a3 ? 2 : 3)"},
               {Fusion::MF_MPP, "a1 >= a2 && a1 >= a3, a2 > a1 && a2 >= a3, a3 > a1 && a3 > a2"}};
  for (const auto& c : cases) {
    SCOPED_TRACE(fusion_name(c.fusion));
    RenderSettings mx = blob_settings();
    mx.fusion = c.fusion;
    mx.packet = 0;  // the one-ray kernel for both: ray packets round Phong differently
    RenderSettings ex = mx;
    ex.decision = Decision::Expression;
    ex.expression = parse_decision_expression(c.expr, 3, is_mpp(c.fusion), kDecisionAll);
    const Image a = r.render(mx), b = r.render(ex);
    EXPECT_EQ(max_diff(a, b), 0.0);
    EXPECT_EQ(max_diff(render_reference(sc.grid, sc.planar, 3, mx),
                       render_reference(sc.grid, sc.planar, 3, ex)),
              0.0);
  }
}

TEST(Decision, SceneAndCommandLineTakeBothKinds) {
  const std::string dir = test::scratch_dir();
  const Blobs sc = blobs();
  for (int k = 0; k < 3; ++k) {
    std::vector<float> v(sc.planar.begin() + k * sc.grid.voxels(),
                         sc.planar.begin() + (k + 1) * sc.grid.voxels());
    write_nifti(dir + "/c" + std::to_string(k) + ".nii.gz", Volume::from_float(sc.grid, v));
  }
  auto scene = [&](const std::string& fusion) {
    return R"({"output": {"size": [32, 24]}, "clusters": [{"objects": [{"file": "c0.nii.gz"},
             {"file": "c1.nii.gz"}, {"file": "c2.nii.gz"}], "fusion": )" +
           fusion + "}]}";
  };
  auto error = [&](const std::string& fusion) {
    return test::error_of([&] { parse_scene(scene(fusion), "scene.json", dir); });
  };
  const Scene e = parse_scene(
      scene(R"({"method": "P&GF-OPP", "decision": {"expression": "p2 > 0.3 && g1 < 40 ? 2 : 1"}})"),
      "scene.json", dir);
  EXPECT_EQ(e.clusters[0].decision, Decision::Expression);
  EXPECT_EQ(e.clusters[0].expression.text, "p2 > 0.3 && g1 < 40 ? 2 : 1");
  const Scene t = parse_scene(
      scene(R"({"method": "MF-MPP", "decision": {"ranges": [{"when": {"a1": [0.2, null]},
              "weights": [1, 0, 0]}], "default": [1, 1, 1]}})"),
      "scene.json", dir);
  EXPECT_EQ(t.clusters[0].decision, Decision::Ranges);
  EXPECT_EQ(t.clusters[0].ranges.rules.size(), 1u);
  EXPECT_TRUE(has(
      error(R"({"method": "PF-OPP", "decision": {"expression": "p2 > 0.3 && g1 < 40 ? 2 : 1"}})"),
      "scene.json: clusters[0].fusion.decision.expression: column 13: \"g1\": this "
      "method's decision does not read gradient magnitudes (it reads p, m)"));
  EXPECT_TRUE(has(
      error(
          R"({"method": "MF-OPP", "decision": {"ranges": [{"when": {"q2": 1}, "select": 1}], "default": 1}})"),
      "scene.json: clusters[0].fusion.decision.ranges[0].when.q2: column 1: unknown "
      "name \"q2\""));
  EXPECT_TRUE(has(error(R"({"method": "PF-OPP", "decision": {"expresion": "p1"}})"),
                  "clusters[0].fusion.decision: expected max, proportional, fixed"));
  EXPECT_TRUE(has(error(R"({"method": "PF-OPP", "decision": "expression"})"),
                  "clusters[0].fusion.decision: give the expression as an object"));
  EXPECT_TRUE(has(error(R"({"method": "PF-OPP", "decision": "maxx"})"),
                  "clusters[0].fusion.decision: unknown decision \"maxx\""));
  // The scene renders with its expression; the CLI takes both kinds and reports columns.
  std::ofstream(dir + "/s.json") << scene(
      R"({"method": "PF-OPP", "decision": {"expression": "m3 >= 2 ? 3 : 1"}})");
  const std::string cli = VOXFUSE_CLI;
  ASSERT_EQ(
      std::system((cli + " render -q " + dir + "/s.json -o " + dir + "/s.png > /dev/null").c_str()),
      0);
  EXPECT_TRUE(std::filesystem::exists(dir + "/s.png"));
  const std::string chans = cli + " render -q " + dir + "/c0.nii.gz " + dir + "/c1.nii.gz " + dir +
                            "/c2.nii.gz --size 32 24 ";
  ASSERT_EQ(std::system((chans + "--mode PF-OPP --decision 'expr:p1 > p2 ? 1 : 3' -o " + dir +
                         "/e.png > /dev/null")
                            .c_str()),
            0);
  std::ofstream(dir + "/t.json")
      << R"({"ranges": [{"when": {"a1": [0.2, null]}, "weights": [1, 0, 0]}], "default": [1, 1, 1]})";
  ASSERT_EQ(std::system((chans + "--mode SF-MPP --decision ranges:" + dir + "/t.json -o " + dir +
                         "/r.png > /dev/null")
                            .c_str()),
            0);
  const std::string log = dir + "/err.txt";
  EXPECT_NE(std::system((chans + "--mode PF-OPP --decision 'expr:p1 > q2 ? 1 : 3' -o " + dir +
                         "/x.png 2> " + log)
                            .c_str()),
            0);
  std::ifstream in(log);
  const std::string msg((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  EXPECT_TRUE(has(msg, "--decision expr: column 6: unknown name \"q2\"")) << msg;
}
