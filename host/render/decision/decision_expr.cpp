// Decision expressions: a small recursive-descent parser with its checks (every error names
// the column), the OpenCL C emitted from the tree, and the tree's interpretation for the
// scalar reference with the kernel's own helpers (kernels/common/decision.h).
#include <algorithm>
#include <cstdio>
#include <cstdlib>
#include <cstring>

#include "common/decision.h"
#include "voxfuse/decision.hpp"

namespace voxfuse {

namespace {

// Input kinds (VF_IN_*): name prefix and what they are. The colour channels share one
// DecisionInputKind bit (kDecisionC).
const char* const kKindPrefix[] = {"p", "g", "m", "a", "red", "green", "blue"};
const char* const kKindName[] = {
    "properties", "gradient magnitudes", "material indices", "opacities", "colours", "colours",
    "colours"};
constexpr int kKinds = 7;
unsigned kind_bit(int kind) {
  return kind >= VF_IN_RED ? unsigned(kDecisionC) : 1u << kind;
}

std::string one_line(const std::string& text) {
  std::string s;
  for (char c : text.substr(0, 200)) s += (c == '\n' || c == '\r' || c == '\t') ? ' ' : c;
  return text.size() > 200 ? s + "..." : s;
}

std::string detail_of(int column, const std::string& message, const std::string& text) {
  return (column > 0 ? "column " + std::to_string(column) + ": " : std::string()) + message +
         ": \"" + one_line(text) + "\"";
}

std::string number_text(float v) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "%g", double(v));
  return buf;
}

struct Token {
  enum Kind { End, Number, Name, Op } kind = End;
  std::string text;
  size_t pos = 0;  // 0-based
};

class Parser {
 public:
  Parser(const std::string& text, int n, bool mpp, unsigned allowed)
      : text_(text), n_(n), allowed_(allowed) {
    e_.text = text;
    e_.inputs = n;
    e_.mpp = mpp;
  }

  DecisionExpr run() {
    if (n_ < 1 || n_ > VF_RC_MAX_PROPS)
      fail(0,
           "needs 1 to " + std::to_string(VF_RC_MAX_PROPS) + " inputs, got " + std::to_string(n_));
    if (text_.size() > kDecisionMaxText)
      fail(0, "longer than " + std::to_string(kDecisionMaxText) + " characters");
    next();
    if (tok_.kind == Token::End) fail(col(), "empty expression");
    for (;;) {
      const int root = expr(0);
      if (!e_.mpp) check_index(root);
      e_.roots.push_back(root);
      if (tok_.kind == Token::Op && tok_.text == ",") {
        if (!e_.mpp)
          fail(col(), "an OPP decision is one expression (a list of weights is for MPP)");
        if (e_.roots.size() == size_t(n_))
          fail(col(),
               "expected " + std::to_string(n_) + " comma-separated weight expressions, got more");
        next();
        continue;
      }
      break;
    }
    if (tok_.kind != Token::End) fail(col(), "unexpected \"" + shown() + "\"");
    if (e_.mpp && e_.roots.size() != size_t(n_))
      fail(int(text_.size()) + 1, "expected " + std::to_string(n_) +
                                      " comma-separated weight expressions, got " +
                                      std::to_string(e_.roots.size()));
    return std::move(e_);
  }

 private:
  [[noreturn]] void fail(int column, const std::string& message) const {
    throw DecisionError(column, message, text_);
  }
  int col() const { return int(tok_.pos) + 1; }
  std::string shown() const {  // the token for a message, shortened
    return tok_.text.size() > 32 ? tok_.text.substr(0, 32) + "..." : tok_.text;
  }

  void next() {
    size_t i = pos_;
    while (i < text_.size() &&
           (text_[i] == ' ' || text_[i] == '\t' || text_[i] == '\n' || text_[i] == '\r'))
      ++i;
    tok_ = Token{};
    tok_.pos = i;
    if (i >= text_.size()) {
      pos_ = i;
      return;
    }
    const char c = text_[i];
    auto is_alpha = [](char ch) {
      return (ch >= 'a' && ch <= 'z') || (ch >= 'A' && ch <= 'Z') || ch == '_';
    };
    auto is_digit = [](char ch) { return ch >= '0' && ch <= '9'; };
    size_t j = i;
    if (is_alpha(c)) {
      while (j < text_.size() && (is_alpha(text_[j]) || is_digit(text_[j]))) ++j;
      tok_.kind = Token::Name;
    } else if (is_digit(c) || (c == '.' && i + 1 < text_.size() && is_digit(text_[i + 1]))) {
      while (j < text_.size() && is_digit(text_[j])) ++j;
      if (j < text_.size() && text_[j] == '.') {
        ++j;
        while (j < text_.size() && is_digit(text_[j])) ++j;
      }
      if (j < text_.size() && (text_[j] == 'e' || text_[j] == 'E')) {
        size_t k = j + 1;
        if (k < text_.size() && (text_[k] == '+' || text_[k] == '-')) ++k;
        if (k >= text_.size() || !is_digit(text_[k]))
          fail(int(j) + 1, "malformed number (an exponent needs digits)");
        while (k < text_.size() && is_digit(text_[k])) ++k;
        j = k;
      }
      if (j < text_.size() && (is_alpha(text_[j]) || text_[j] == '.'))
        fail(int(j) + 1,
             "malformed number \"" + text_.substr(i, std::min<size_t>(j + 1 - i, 32)) + "\"");
      tok_.kind = Token::Number;
    } else {
      static const char* const two[] = {"<=", ">=", "==", "!=", "&&", "||"};
      tok_.kind = Token::Op;
      j = i + 1;
      for (const char* t : two)
        if (text_.compare(i, 2, t) == 0) j = i + 2;
      if (j == i + 1 && !std::strchr("<>!+-*/?:(),", c)) {
        if (c == '&' || c == '|')
          fail(int(i) + 1,
               std::string("unexpected \"") + c + "\" (did you mean \"" + c + c + "\"?)");
        if (c == '=') fail(int(i) + 1, "unexpected \"=\" (did you mean \"==\"?)");
        const unsigned char u = static_cast<unsigned char>(c);
        char buf[16];
        if (u < 32 || u >= 127)
          std::snprintf(buf, sizeof buf, "byte 0x%02x", u);
        else
          std::snprintf(buf, sizeof buf, "\"%c\"", c);
        fail(int(i) + 1, std::string("unexpected character ") + buf);
      }
    }
    tok_.text = text_.substr(i, j - i);
    pos_ = j;
  }

  bool is_op(const char* op) const { return tok_.kind == Token::Op && tok_.text == op; }
  void expect(const char* op, const std::string& what) {
    if (!is_op(op))
      fail(col(), "expected \"" + std::string(op) + "\" " + what +
                      (tok_.kind == Token::End ? ", got the end" : ", got \"" + shown() + "\""));
    next();
  }

  int depth_of(int i) const { return i < 0 ? 0 : depth_[i]; }
  int add(DecisionExpr::Op op, int column, int a = -1, int b = -1, int c = -1) {
    if (e_.nodes.size() >= kDecisionMaxNodes)
      fail(column, "more than " + std::to_string(kDecisionMaxNodes) + " terms");
    const int d = 1 + std::max({depth_of(a), depth_of(b), depth_of(c)});
    if (d > kDecisionMaxDepth)
      fail(column, "nested deeper than " + std::to_string(kDecisionMaxDepth) + " levels");
    DecisionExpr::Node nd;
    nd.op = op;
    nd.a = a, nd.b = b, nd.c = c;
    nd.column = column;
    e_.nodes.push_back(nd);
    depth_.push_back(d);
    return int(e_.nodes.size()) - 1;
  }
  // Recursion guard: every descent that can nest (brackets, unary, ?:) counts one level.
  void enter(int level) const {
    if (level > kDecisionMaxDepth)
      fail(col(), "nested deeper than " + std::to_string(kDecisionMaxDepth) + " levels");
  }

  int expr(int level) {
    enter(level);
    const int c = or_(level);
    if (!is_op("?")) return c;
    const int column = col();
    next();
    const int a = expr(level + 1);
    expect(":", "in ?:");
    const int b = expr(level + 1);
    return add(DecisionExpr::Cond, column, c, a, b);
  }
  int or_(int level) {
    int l = and_(level);
    while (is_op("||")) {
      const int column = col();
      next();
      l = add(DecisionExpr::Or, column, l, and_(level));
    }
    return l;
  }
  int and_(int level) {
    int l = cmp(level);
    while (is_op("&&")) {
      const int column = col();
      next();
      l = add(DecisionExpr::And, column, l, cmp(level));
    }
    return l;
  }
  int cmp(int level) {
    int l = sum(level);
    static const std::pair<const char*, DecisionExpr::Op> ops[] = {
        {"<", DecisionExpr::Lt},  {"<=", DecisionExpr::Le}, {">", DecisionExpr::Gt},
        {">=", DecisionExpr::Ge}, {"==", DecisionExpr::Eq}, {"!=", DecisionExpr::Ne}};
    for (const auto& [t, op] : ops)
      if (is_op(t)) {
        const int column = col();
        next();
        l = add(op, column, l, sum(level));
        for (const auto& [t2, op2] : ops) {
          (void)op2;
          if (is_op(t2)) fail(col(), "comparisons do not chain (write a < b && b < c)");
        }
        break;
      }
    return l;
  }
  int sum(int level) {
    int l = prod(level);
    while (is_op("+") || is_op("-")) {
      const auto op = is_op("+") ? DecisionExpr::Add : DecisionExpr::Sub;
      const int column = col();
      next();
      l = add(op, column, l, prod(level));
    }
    return l;
  }
  int prod(int level) {
    int l = unary(level);
    while (is_op("*") || is_op("/")) {
      const auto op = is_op("*") ? DecisionExpr::Mul : DecisionExpr::Div;
      const int column = col();
      next();
      l = add(op, column, l, unary(level));
    }
    return l;
  }
  int unary(int level) {
    enter(level);
    if (is_op("-") || is_op("!") || is_op("+")) {
      const bool neg = is_op("-"), plus = is_op("+");
      const int column = col();
      next();
      const int a = unary(level + 1);
      if (plus) return a;
      return add(neg ? DecisionExpr::Neg : DecisionExpr::Not, column, a);
    }
    return primary(level);
  }
  int primary(int level) {
    const int column = col();
    if (tok_.kind == Token::End) fail(column, "unexpected end of the expression");
    if (tok_.kind == Token::Number) {
      const double v = std::strtod(tok_.text.c_str(), nullptr);
      if (!(std::fabs(v) <= 3.4e38)) fail(column, "number " + shown() + " is out of range");
      const int i = add(DecisionExpr::Num, column);
      e_.nodes[i].value = float(v);
      next();
      return i;
    }
    if (is_op("(")) {
      next();
      const int i = expr(level + 1);
      expect(")", "to close the \"(\" at column " + std::to_string(column));
      return i;
    }
    if (tok_.kind != Token::Name) fail(column, "unexpected \"" + shown() + "\"");
    const std::string name = tok_.text;
    next();
    static const std::pair<const char*, int> funcs[] = {
        {"min", 2}, {"max", 2}, {"abs", 1}, {"clamp", 3}};
    for (const auto& [f, arity] : funcs)
      if (name == f) {
        if (!is_op("(")) fail(col(), "expected \"(\" after " + name);
        next();
        int args[3] = {-1, -1, -1}, count = 0;
        for (;;) {
          if (count == arity)
            fail(col(),
                 name + " takes " + std::to_string(arity) + " argument" + (arity == 1 ? "" : "s"));
          args[count++] = expr(level + 1);
          if (!is_op(",")) break;
          next();
        }
        if (count != arity)
          fail(col(), name + " takes " + std::to_string(arity) + " argument" +
                          (arity == 1 ? "" : "s") + ", got " + std::to_string(count));
        expect(")", "to close " + name + "(");
        const auto op = name == "min"   ? DecisionExpr::Min
                        : name == "max" ? DecisionExpr::Max
                        : name == "abs" ? DecisionExpr::Abs
                                        : DecisionExpr::Clamp;
        return add(op, column, args[0], args[1], args[2]);
      }
    return variable(name, column);
  }
  int variable(const std::string& full, int column) {
    // Names go into messages; a hostile one is shown shortened.
    const std::string name = full.size() > 32 ? full.substr(0, 32) + "..." : full;
    const std::string range = std::to_string(n_);
    // The longest prefix followed by digits only: p1, g2, m3, a1, red1, green2, blue3.
    int kind = -1;
    size_t digits_at = 0;
    for (int kd = 0; kd < kKinds; ++kd) {
      const size_t len = std::strlen(kKindPrefix[kd]);
      if (full.size() <= len || full.compare(0, len, kKindPrefix[kd]) != 0) continue;
      bool digits = true;
      for (size_t i = len; digits && i < full.size(); ++i)
        digits = full[i] >= '0' && full[i] <= '9';
      if (digits) kind = kd, digits_at = len;
    }
    if (kind < 0) {
      std::string inputs;
      for (int kd = 0; kd < kKinds; ++kd)
        if (allowed_ & kind_bit(kd))
          inputs += std::string(inputs.empty() ? "" : ", ") + kKindPrefix[kd] + "1.." +
                    kKindPrefix[kd] + range;
      fail(column, "unknown name \"" + name + "\" (inputs are " + inputs +
                       "; functions min, max, abs, clamp)");
    }
    const std::string number = full.substr(digits_at);
    const long idx = number.size() > 6 ? 1000000 : std::strtol(number.c_str(), nullptr, 10);
    if (idx < 1 || idx > n_)
      fail(column, "\"" + name + "\" names input " +
                       (idx > 999999 ? std::string("beyond 999999") : std::to_string(idx)) +
                       " but there " + (n_ == 1 ? "is 1 input" : "are " + range + " inputs") +
                       " (they count from 1)");
    if (!(allowed_ & kind_bit(kind)))
      fail(column, "\"" + name + "\": this method's decision does not read " + kKindName[kind] +
                       " (it reads " + decision_input_names(allowed_) + ")");
    e_.uses |= kind_bit(kind);
    const int i = add(DecisionExpr::Var, column);
    e_.nodes[i].kind = kind;
    e_.nodes[i].slot = int(idx - 1);
    return i;
  }
  // An OPP result that is a constant (directly or as a branch of ?:) must be an index 1..n.
  void check_index(int i) {
    const auto& nd = e_.nodes[i];
    if (nd.op == DecisionExpr::Cond) {
      check_index(nd.b);
      check_index(nd.c);
    } else if (nd.op == DecisionExpr::Num) {
      if (!(nd.value >= 1 && nd.value <= n_ && nd.value == std::floor(nd.value)))
        fail(nd.column, "index " + number_text(nd.value) + " is not one of 1.." +
                            std::to_string(n_) +
                            " (an OPP decision returns the 1-based index of an input)");
    }
  }

  const std::string& text_;
  int n_;
  unsigned allowed_;
  size_t pos_ = 0;
  Token tok_;
  DecisionExpr e_;
  std::vector<int> depth_;
};

// --- emission ---
std::string literal(float v) {
  char buf[40];
  std::snprintf(buf, sizeof buf, "VF_XF(%.9ef)", double(v));
  return buf;
}

std::string emit(const DecisionExpr& e, int i) {
  const auto& n = e.nodes[i];
  auto A = [&] { return emit(e, n.a); };
  auto B = [&] { return emit(e, n.b); };
  auto call = [&](const char* f, int args) {
    std::string s = std::string(f) + "(" + emit(e, n.a);
    if (args > 1) s += ", " + emit(e, n.b);
    if (args > 2) s += ", " + emit(e, n.c);
    return s + ")";
  };
  switch (n.op) {
    case DecisionExpr::Num:
      return literal(n.value);
    case DecisionExpr::Var: {
      const std::string slot = "[" + std::to_string(n.slot) + "]";
      if (n.kind == VF_IN_P) return "(P)" + slot;
      if (n.kind == VF_IN_G) return "(G)" + slot;
      if (n.kind == VF_IN_M) return "VF_X(label)((P)" + slot + ")";
      if (n.kind == VF_IN_A) return "(A)" + slot;
      return "(C)[" + std::to_string(n.slot * 4 + n.kind - VF_IN_RED) + "]";
    }
    case DecisionExpr::Neg:
      return "(-" + A() + ")";
    case DecisionExpr::Not:
      return call("VF_X(not)", 1);
    case DecisionExpr::Add:
      return "(" + A() + " + " + B() + ")";
    case DecisionExpr::Sub:
      return "(" + A() + " - " + B() + ")";
    case DecisionExpr::Mul:
      return "(" + A() + " * " + B() + ")";
    case DecisionExpr::Div:
      return "(" + A() + " / " + B() + ")";
    case DecisionExpr::Lt:
      return call("VF_X(lt)", 2);
    case DecisionExpr::Le:
      return call("VF_X(le)", 2);
    case DecisionExpr::Gt:
      return call("VF_X(gt)", 2);
    case DecisionExpr::Ge:
      return call("VF_X(ge)", 2);
    case DecisionExpr::Eq:
      return call("VF_X(eq)", 2);
    case DecisionExpr::Ne:
      return call("VF_X(ne)", 2);
    case DecisionExpr::And:
      return call("VF_X(and)", 2);
    case DecisionExpr::Or:
      return call("VF_X(or)", 2);
    case DecisionExpr::Cond:
      return call("VF_X(sel)", 3);
    case DecisionExpr::Min:
      return call("VF_X(min)", 2);
    case DecisionExpr::Max:
      return call("VF_X(max)", 2);
    case DecisionExpr::Abs:
      return call("VF_X(abs)", 1);
    case DecisionExpr::Clamp:
      return call("VF_X(clamp)", 3);
  }
  return "0.0f";
}

float eval(const DecisionExpr& e, int i, const float* p, const float* g, const float* a,
           const float* c) {
  const auto& n = e.nodes[i];
  auto A = [&] { return eval(e, n.a, p, g, a, c); };
  auto B = [&] { return eval(e, n.b, p, g, a, c); };
  auto C = [&] { return eval(e, n.c, p, g, a, c); };
  switch (n.op) {
    case DecisionExpr::Num:
      return n.value;
    case DecisionExpr::Var:
      return vf_decision_input(p, g, a, c, n.kind * VF_RC_MAX_PROPS + n.slot);
    case DecisionExpr::Neg:
      return -A();
    case DecisionExpr::Not:
      return vf_x_not(A());
    case DecisionExpr::Add: {
      const float x = A(), y = B();
      return x + y;
    }
    case DecisionExpr::Sub: {
      const float x = A(), y = B();
      return x - y;
    }
    case DecisionExpr::Mul: {
      const float x = A(), y = B();
      return x * y;
    }
    case DecisionExpr::Div: {
      const float x = A(), y = B();
      return x / y;
    }
    case DecisionExpr::Lt:
      return vf_x_lt(A(), B());
    case DecisionExpr::Le:
      return vf_x_le(A(), B());
    case DecisionExpr::Gt:
      return vf_x_gt(A(), B());
    case DecisionExpr::Ge:
      return vf_x_ge(A(), B());
    case DecisionExpr::Eq:
      return vf_x_eq(A(), B());
    case DecisionExpr::Ne:
      return vf_x_ne(A(), B());
    case DecisionExpr::And:
      return vf_x_and(A(), B());
    case DecisionExpr::Or:
      return vf_x_or(A(), B());
    case DecisionExpr::Cond: {
      const float c = A(), x = B(), y = C();
      return vf_x_sel(c, x, y);
    }
    case DecisionExpr::Min: {
      const float x = A(), y = B();
      return vf_min(x, y);
    }
    case DecisionExpr::Max: {
      const float x = A(), y = B();
      return vf_max(x, y);
    }
    case DecisionExpr::Abs:
      return vf_x_abs(A());
    case DecisionExpr::Clamp: {
      const float x = A(), lo = B(), hi = C();
      return vf_x_clamp(x, lo, hi);
    }
  }
  return 0.0f;
}

}  // namespace

DecisionError::DecisionError(int column, const std::string& message, const std::string& text)
    : Error("decision: " + detail_of(column, message, text)),
      column_(column),
      detail_(detail_of(column, message, text)) {}

std::string decision_input_names(unsigned kinds) {
  std::string s;
  for (int k = 0; k < 4; ++k)
    if (kinds & (1u << k)) s += std::string(s.empty() ? "" : ", ") + kKindPrefix[k];
  if (kinds & kDecisionC) s += std::string(s.empty() ? "" : ", ") + "red, green, blue";
  return s.empty() ? "nothing" : s;
}

DecisionExpr parse_decision_expression(const std::string& text, int n_inputs, bool mpp,
                                       unsigned allowed) {
  return Parser(text, n_inputs, mpp, allowed).run();
}

std::string emit_decision_opencl(const DecisionExpr& e) {
  if (e.empty()) throw Error("decision: no expression to emit");
  // The text goes into a comment: keep it from closing the comment or continuing a line.
  std::string shown = one_line(e.text);
  for (size_t at; (at = shown.find("*/")) != std::string::npos;) shown.replace(at, 2, "* /");
  for (char& c : shown)
    if (c == '\\' || static_cast<unsigned char>(c) >= 127) c = ' ';
  std::string s = "/* voxfuse decision expression: " + shown + " */\n";
  if (!e.mpp) return s + "#define VF_EXPR_OPP(P, G, A, C) " + emit(e, e.roots[0]) + "\n";
  s += "#define VF_EXPR_MPP(P, G, A, C, W) {";
  for (size_t i = 0; i < e.roots.size(); ++i)
    s += " (W)[" + std::to_string(i) + "] = " + emit(e, e.roots[i]) + ";";
  return s + " }\n";
}

void eval_decision_expression(const DecisionExpr& e, const float* p, const float* g, const float* a,
                              const float* c, float* out) {
  for (size_t i = 0; i < e.roots.size(); ++i) out[i] = eval(e, e.roots[i], p, g, a, c);
}

}  // namespace voxfuse
