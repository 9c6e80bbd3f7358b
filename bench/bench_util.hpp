// Small helpers for the benchmarks: the command line, timing, min/median, JSON output.
#pragma once

#include <CLI/CLI.hpp>
#include <algorithm>
#include <chrono>
#include <cmath>
#include <iostream>
#include <optional>
#include <string>
#include <vector>

#include "voxfuse/io.hpp"

namespace voxfuse::bench {

// --- Command line ---

/// Parses a bench's command line (app named after the bench). Returns the status main should
/// exit with, or nothing when the bench should run: --help prints the usage on stdout and
/// gives 0; an unknown option or a bad value gives one line "NAME: error: ..." on stderr
/// and 1 (not CLI11's own codes), before anything is measured or printed on stdout.
inline std::optional<int> parse_command_line(CLI::App& app, int argc, char** argv) {
  try {
    app.parse(argc, argv);
  } catch (const CLI::CallForHelp& e) {
    return app.exit(e);
  } catch (const CLI::CallForAllHelp& e) {
    return app.exit(e);
  } catch (const CLI::ParseError& e) {
    std::string m = e.what();
    if (auto nl = m.find('\n'); nl != std::string::npos) m.resize(nl);
    std::cerr << app.get_name() << ": error: " << m << " (see --help)\n";
    return 1;
  }
  return std::nullopt;
}

/// A count option such as --reps N: an integer in [1, max].
inline CLI::Option* add_count(CLI::App& app, const std::string& name, int& value,
                              const std::string& what, int max = 1000000) {
  return app.add_option(name, value, what)->check(CLI::Range(1, max))->capture_default_str();
}

inline double now_s() {
  return std::chrono::duration<double>(std::chrono::steady_clock::now().time_since_epoch()).count();
}

struct Stats {
  double min = 0, median = 0;
  int n = 0;
};

inline Stats stats(std::vector<double> v) {
  Stats s;
  s.n = static_cast<int>(v.size());
  if (v.empty()) return s;
  std::sort(v.begin(), v.end());
  s.min = v.front();
  s.median = v.size() % 2 ? v[v.size() / 2] : 0.5 * (v[v.size() / 2 - 1] + v[v.size() / 2]);
  return s;
}

// --- Image error for the rendering front (bench_render --front) ---
// Both images are first quantised as their PNGs would be (round(clamp(v) * 255) / 255), so
// bench/peers/image_metrics.py gets the same figures from the written PNGs.

/// Luminance Y = 0.299 R + 0.587 G + 0.114 B of the 8-bit-quantised image, in [0, 1].
inline std::vector<double> luminance8(const Image& im) {
  std::vector<double> y(size_t(im.width) * im.height);
  auto q = [](float v) { return std::lround(std::clamp(v, 0.0f, 1.0f) * 255.0f) / 255.0; };
  for (size_t i = 0; i < y.size(); ++i)
    y[i] =
        0.299 * q(im.rgba[4 * i]) + 0.587 * q(im.rgba[4 * i + 1]) + 0.114 * q(im.rgba[4 * i + 2]);
  return y;
}

/// RMSE over the R, G, B values of the quantised images (same size), in [0, 1] units.
inline double image_rmse(const Image& a, const Image& b) {
  auto q = [](float v) { return std::lround(std::clamp(v, 0.0f, 1.0f) * 255.0f) / 255.0; };
  double s = 0;
  const size_t n = size_t(a.width) * a.height;
  for (size_t i = 0; i < n; ++i)
    for (int c = 0; c < 3; ++c) {
      const double d = q(a.rgba[4 * i + c]) - q(b.rgba[4 * i + c]);
      s += d * d;
    }
  return std::sqrt(s / (3.0 * n));
}

/// Mean SSIM (Wang et al. 2004) of the luminances: 11-tap Gaussian window, sigma 1.5,
/// normalised to sum 1, over the positions where the window fits (no padding); K1 = 0.01,
/// K2 = 0.03, dynamic range 1.
inline double image_ssim(const Image& a, const Image& b) {
  const int W = a.width, H = a.height, R = 5;
  double g[2 * R + 1], gs = 0;
  for (int i = -R; i <= R; ++i) gs += g[i + R] = std::exp(-0.5 * i * i / (1.5 * 1.5));
  for (double& v : g) v /= gs;
  const auto x = luminance8(a), y = luminance8(b);
  // Separable filtering of x, y, x^2, y^2, xy: rows first, then columns, valid region.
  const int w2 = W - 2 * R, h2 = H - 2 * R;
  if (w2 <= 0 || h2 <= 0) return 1.0;
  std::vector<double> f[5];
  for (auto& v : f) v.assign(size_t(w2) * H, 0.0);
  for (int r = 0; r < H; ++r)
    for (int c = 0; c < w2; ++c) {
      double s[5] = {0, 0, 0, 0, 0};
      for (int t = 0; t <= 2 * R; ++t) {
        const double xv = x[size_t(r) * W + c + t], yv = y[size_t(r) * W + c + t], w = g[t];
        s[0] += w * xv, s[1] += w * yv, s[2] += w * xv * xv, s[3] += w * yv * yv,
            s[4] += w * xv * yv;
      }
      for (int k = 0; k < 5; ++k) f[k][size_t(r) * w2 + c] = s[k];
    }
  const double C1 = 0.01 * 0.01, C2 = 0.03 * 0.03;
  double total = 0;
  for (int r = 0; r < h2; ++r)
    for (int c = 0; c < w2; ++c) {
      double m[5] = {0, 0, 0, 0, 0};
      for (int t = 0; t <= 2 * R; ++t)
        for (int k = 0; k < 5; ++k) m[k] += g[t] * f[k][size_t(r + t) * w2 + c];
      const double mx = m[0], my = m[1];
      const double vx = m[2] - mx * mx, vy = m[3] - my * my, cxy = m[4] - mx * my;
      total += ((2 * mx * my + C1) * (2 * cxy + C2)) / ((mx * mx + my * my + C1) * (vx + vy + C2));
    }
  return total / (double(w2) * h2);
}

/// Bilinear upsampling (pixel centres aligned, edges clamped) of a render made at a smaller
/// size, as a viewer that renders at a reduced scale would show it.
inline Image upsample(const Image& in, int W, int H) {
  Image out;
  out.width = W;
  out.height = H;
  out.rgba.resize(size_t(W) * H * 4);
  for (int y = 0; y < H; ++y) {
    const double fy = std::clamp((y + 0.5) * in.height / H - 0.5, 0.0, in.height - 1.0);
    const int y0 = int(fy), y1 = std::min(y0 + 1, in.height - 1);
    const double ty = fy - y0;
    for (int x = 0; x < W; ++x) {
      const double fx = std::clamp((x + 0.5) * in.width / W - 0.5, 0.0, in.width - 1.0);
      const int x0 = int(fx), x1 = std::min(x0 + 1, in.width - 1);
      const double tx = fx - x0;
      for (int c = 0; c < 4; ++c) {
        auto at = [&](int xx, int yy) { return in.rgba[(size_t(yy) * in.width + xx) * 4 + c]; };
        const double top = at(x0, y0) * (1 - tx) + at(x1, y0) * tx;
        const double bot = at(x0, y1) * (1 - tx) + at(x1, y1) * tx;
        out.rgba[(size_t(y) * W + x) * 4 + c] = float(top * (1 - ty) + bot * ty);
      }
    }
  }
  return out;
}

}  // namespace voxfuse::bench
