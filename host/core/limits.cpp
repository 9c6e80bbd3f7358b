// Range descriptions and checks for the table in limits.hpp.
#include "core/limits.hpp"

#include <cmath>
#include <cstdio>

#include "voxfuse/errors.hpp"

namespace voxfuse::limits {

namespace {

std::string num(double v) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "%.6g", v);
  return buf;
}

}  // namespace

std::string describe(const Range& r) {
  std::string s = (r.lo_open ? "(" : "[") + num(r.lo) + ", " + num(r.hi) + (r.hi_open ? ")" : "]");
  if (*r.unit) s += std::string(" ") + r.unit;
  if (r.integer) s += " (whole numbers)";
  return s;
}

std::string problem(double v, const Range& r) {
  if (!std::isfinite(v)) return num(v) + " is not a finite number (expected " + describe(r) + ")";
  if (r.integer && v != std::floor(v))
    return num(v) + " is not a whole number (expected " + describe(r) + ")";
  // A closed bound admits what float rounding makes of it (0.01f is 0.0099999998).
  const double slack_lo = 1e-6 * std::fabs(r.lo), slack_hi = 1e-6 * std::fabs(r.hi);
  const bool below = r.lo_open ? !(v > r.lo) : !(v >= r.lo - slack_lo);
  const bool above = r.hi_open ? !(v < r.hi) : !(v <= r.hi + slack_hi);
  if (below || above) return num(v) + " is outside " + describe(r);
  return "";
}

void require(const std::string& what, double v, const Range& r) {
  const std::string p = problem(v, r);
  if (!p.empty()) throw Error(what + ": " + p);
}

}  // namespace voxfuse::limits
