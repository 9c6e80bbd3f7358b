// User decision functions of the fusion methods (docs/fusion.md "Decision functions"): an
// expression over the sample's inputs, parsed and checked here, emitted as OpenCL C into the
// ray caster's kernel and interpreted by the scalar reference; and a range table (the second
// paper's Eqs. 6-7), rules of intervals with a default, passed to the kernel as parameters.
#pragma once

#include <cmath>
#include <cstdint>
#include <string>
#include <vector>

#include "voxfuse/errors.hpp"

namespace voxfuse {

/// The kinds of input a decision can name, as bits: p_i (property), g_i (gradient
/// magnitude), m_i (material index: the value rounded, the label of a label object), a_i
/// (opacity of the material, or of the shaded colour in CF) and red_i, green_i, blue_i
/// (that material's or colour's channels).
enum DecisionInputKind : unsigned {
  kDecisionP = 1,
  kDecisionG = 2,
  kDecisionM = 4,
  kDecisionA = 8,
  kDecisionC = 16,
  kDecisionAll = 31
};
/// "p, g, m" for a mask.
std::string decision_input_names(unsigned kinds);

/// A decision expression that failed to parse or check: what() is one line,
/// "decision: column C: message: \"text\"", and column() the 1-based column (0: none).
class DecisionError : public Error {
 public:
  DecisionError(int column, const std::string& message, const std::string& text);
  int column() const { return column_; }
  /// what() without the leading "decision: ", for callers that put their own path first.
  const std::string& detail() const { return detail_; }

 private:
  int column_;
  std::string detail_;
};

/// A parsed expression: a tree of nodes in one vector (children before parents).
struct DecisionExpr {
  enum Op : uint8_t {
    Num,
    Var,
    Neg,
    Not,
    Add,
    Sub,
    Mul,
    Div,
    Lt,
    Le,
    Gt,
    Ge,
    Eq,
    Ne,
    And,
    Or,
    Cond,
    Min,
    Max,
    Abs,
    Clamp
  };
  struct Node {
    Op op = Num;
    float value = 0;             ///< Num
    int kind = 0;                ///< Var: VF_IN_P, VF_IN_G, VF_IN_M or VF_IN_A
    int slot = 0;                ///< Var: 0-based input
    int a = -1, b = -1, c = -1;  ///< operands (node indices)
    int column = 0;              ///< 1-based, in text
  };
  std::string text;
  int inputs = 0;     ///< n
  bool mpp = false;   ///< n weight expressions (else one index expression)
  unsigned uses = 0;  ///< DecisionInputKind bits the expression reads
  std::vector<Node> nodes;
  std::vector<int> roots;  ///< one (OPP) or n (MPP)
  bool empty() const { return roots.empty(); }
};

/// Limits that keep any input safe to parse, emit and compile.
constexpr size_t kDecisionMaxText = 4096;  ///< characters
constexpr int kDecisionMaxDepth = 48;      ///< nesting of the tree (brackets in the kernel)
constexpr size_t kDecisionMaxNodes = 1024;

/// Parses and checks `text` for n_inputs objects: OPP one expression whose value is the
/// 1-based index of the chosen object; MPP n comma-separated weight expressions. Grammar:
///   list := expr {"," expr} ; expr := or ["?" expr ":" expr]
///   or := and {"||" and} ; and := cmp {"&&" cmp} ; cmp := sum [("<"|"<="|">"|">="|"=="|"!=") sum]
///   sum := prod {("+"|"-") prod} ; prod := unary {("*"|"/") unary}
///   unary := ("-"|"!"|"+") unary | primary
///   primary := number | NAME | FUNC "(" expr {"," expr} ")" | "(" expr ")"
/// with NAME p1..pn, g1..gn, m1..mn, a1..an, red1..redn, green1..greenn, blue1..bluen (only
/// the kinds in `allowed`) and FUNC min, max
/// (2 args), abs (1), clamp (3). Throws DecisionError naming the column. Never recurses
/// deeper than kDecisionMaxDepth.
DecisionExpr parse_decision_expression(const std::string& text, int n_inputs, bool mpp,
                                       unsigned allowed = kDecisionAll);

/// The OpenCL C the kernel is built with: `#define VF_EXPR_OPP(P, G, A, C) ...` or
/// `#define VF_EXPR_MPP(P, G, A, C, W) ...`, fully parenthesised, over common/decision.h.
std::string emit_decision_opencl(const DecisionExpr& e);

/// Interprets the tree with the kernel's helpers (the reference's side): out[0] the OPP
/// value, or out[0..n-1] the raw MPP weights. p, g, a hold n inputs each, c 4n (rgba rows).
void eval_decision_expression(const DecisionExpr& e, const float* p, const float* g, const float* a,
                              const float* c, float* out);

/// A range table: the first rule whose intervals all hold their inputs gives its result,
/// else the default.
struct RangeRule {
  struct Term {
    int kind = 0, slot = 0;                 ///< as DecisionExpr::Node
    float lo = -HUGE_VALF, hi = HUGE_VALF;  ///< closed; infinite for an open end
  };
  std::vector<Term> when;
  int select = 0;              ///< OPP: 0-based index
  std::vector<float> weights;  ///< MPP: n weights, normalised to sum 1
};
struct RangeTable {
  int inputs = 0;
  bool mpp = false;
  unsigned uses = 0;
  std::vector<RangeRule> rules;  ///< at most kRangeMaxRules
  RangeRule fallback;            ///< the default (its `when` is empty)
  bool empty() const { return inputs == 0; }
};
constexpr int kRangeMaxRules = 16, kRangeMaxTerms = 8;

/// Parses {"ranges": [{"when": {"p2": [0.3, null], "m1": 2}, "select": 2}, ...],
/// "default": 1} (OPP, 1-based like p1..pn) or with "weights": [w1..wn] per rule and a
/// weight list as "default" (MPP). An interval is [lo, hi] (null: open) or one number.
/// Errors name `where` and the JSON path ("scene.json: clusters[0].fusion.decision.ranges[1]
/// .when.q1: unknown input ..."); a `where` ending in ':' is a file or an option of its own
/// ("render: t.json:" gives "render: t.json: ranges[1].when.q1: ..."). Throws Error.
RangeTable parse_range_table(const std::string& json_text, int n_inputs, bool mpp, unsigned allowed,
                             const std::string& where);

}  // namespace voxfuse
