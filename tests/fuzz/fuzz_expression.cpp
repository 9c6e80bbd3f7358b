// Fuzzes the decision-expression parser (parse_decision_expression): the first input byte
// picks the input count (1 to 4) and OPP or MPP, the rest is the expression text. It must
// throw voxfuse::Error (DecisionError) or return a tree that emits OpenCL and evaluates
// without crashing; nothing may throw anything else.
#include <cstdint>
#include <string>
#include <vector>

#include "voxfuse/decision.hpp"
#include "voxfuse/errors.hpp"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  if (size == 0) return 0;
  const int n = 1 + (data[0] & 3);
  const bool mpp = data[0] & 4;
  const std::string text(reinterpret_cast<const char*>(data + 1), size - 1);
  try {
    const voxfuse::DecisionExpr e = voxfuse::parse_decision_expression(text, n, mpp);
    if (voxfuse::emit_decision_opencl(e).empty()) __builtin_trap();
    std::vector<float> p(n, 0.5f), g(n, 2.0f), a(n, 0.25f), c(4 * n, 0.75f), out(n, 0.0f);
    voxfuse::eval_decision_expression(e, p.data(), g.data(), a.data(), c.data(), out.data());
  } catch (const voxfuse::Error&) {
  }
  return 0;
}
