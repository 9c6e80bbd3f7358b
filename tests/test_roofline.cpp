// Roofline probes (bench/roofline/roofline.cl) against their scalar references and closed forms.
#include <gtest/gtest.h>

#include <cmath>
#include <random>

#include "roofline.hpp"
#include "roofline_shared.h"
#include "test_util.hpp"
#include "voxfuse/errors.hpp"

using namespace voxfuse;

namespace {

// Declared tolerances. Triad: one multiply-add in float; the device may contract it into an
// fma (one rounding instead of two), so allow an ulp or two. FMA loop: the same fma chain on
// both sides; only the final sums may be re-associated by the compiler.
constexpr test::Tolerance kTriadTol{1e-6, 3e-7};
constexpr test::Tolerance kFmaTol{1e-5, 1e-6};
// The closed form is in double; the float chain accumulates one rounding per iteration.
constexpr test::Tolerance kClosedFormTol{1e-4, 1e-4};

std::shared_ptr<Device> device() {
  static auto d = Device::open();
  return d;
}

}  // namespace

TEST(Roofline, TriadMatchesReference) {
  const size_t n = 16 * 1000 + 16 * 7;
  std::vector<float> b(n), c(n);
  std::mt19937 rng(3);
  std::uniform_real_distribution<float> u(-10, 10);
  for (size_t i = 0; i < n; ++i) b[i] = u(rng), c[i] = u(rng);
  RooflineProbes p(device());
  p.set_triad_inputs(b, c);
  EXPECT_GT(p.run_triad(2.5f), 0.0);
  const auto a = p.triad_result();
  const auto ref = roofline_triad_reference(b, c, 2.5f);
  ASSERT_EQ(a.size(), n);
  for (size_t i = 0; i < n; ++i)
    ASSERT_TRUE(kTriadTol.ok(a[i], ref[i])) << i << ": device " << a[i] << " reference " << ref[i];
  // A second run with another scalar overwrites a.
  p.run_triad(-1.0f);
  const auto a2 = p.triad_result();
  const auto ref2 = roofline_triad_reference(b, c, -1.0f);
  for (size_t i = 0; i < n; ++i) ASSERT_TRUE(kTriadTol.ok(a2[i], ref2[i])) << i;
}

TEST(Roofline, FmaLoopMatchesReferenceAndClosedForm) {
  const size_t items = 2000;  // past 997, so the start's item % 997 wraps
  RooflineProbes p(device());
  for (int iterations : {0, 1, 37, 1000}) {
    const float mul = 0.999f, add = 0.001f;
    EXPECT_GE(p.run_fma(items, iterations, mul, add), 0.0);
    const auto out = p.fma_result();
    const auto ref = roofline_fma_reference(items, iterations, mul, add);
    ASSERT_EQ(out.size(), items);
    for (size_t i = 0; i < items; ++i) {
      ASSERT_TRUE(kFmaTol.ok(out[i], ref[i])) << "iterations " << iterations << " item " << i
                                              << ": device " << out[i] << " reference " << ref[i];
      // x_n = f + m^n (x_0 - f) with the fixed point f = add / (1 - mul), in double.
      const double m = mul, f = add / (1.0 - m), mn = std::pow(m, iterations);
      double sum = 0;
      for (int c = 0; c < VF_ROOFLINE_CHAINS; ++c)
        for (int l = 0; l < VF_ROOFLINE_LANES; ++l)
          sum += f + mn * (double(vf_roofline_start(vf_uint(i), c, l)) - f);
      ASSERT_TRUE(kClosedFormTol.ok(out[i], sum))
          << "iterations " << iterations << " item " << i << ": device " << out[i]
          << " closed form " << sum;
    }
  }
}

TEST(Roofline, RefusesBadTriadInputs) {
  RooflineProbes p(device());
  EXPECT_NE(test::error_of([&] { p.run_triad(1); }).find("before set_triad_inputs"),
            std::string::npos);
  const std::string m =
      test::error_of([&] { p.set_triad_inputs(std::vector<float>(20), std::vector<float>(20)); });
  EXPECT_NE(m.find("multiple of 16"), std::string::npos) << m;
}
