// The accepted range of every number a user gives voxfuse, in one table: command-line options
// check them as they are parsed (cli/option_checks.hpp), scene files field by field, and the
// library's entry points (phantom, classify, surfaces, render setup) once more for callers of
// the API. Each message names the option or field, the value and the range.
#pragma once

#include <string>

namespace voxfuse::limits {

/// A closed or half-open interval of finite numbers, with the unit messages show.
struct Range {
  double lo, hi;
  bool lo_open = false;  ///< lo itself is excluded ("above 0")
  bool hi_open = false;  ///< hi itself is excluded
  const char* unit = "";
  bool integer = false;  ///< only whole numbers
};

/// "[0.01, 100] voxels", "(0, 180) degrees", "[1, 16] (whole numbers)".
std::string describe(const Range& r);
/// "" when v is a finite number in r, else why not: "1e-09 is outside [0.01, 100] voxels",
/// "nan is not a finite number (expected [0, 1])".
std::string problem(double v, const Range& r);
/// Throws Error "WHAT: problem" when v is not in r.
void require(const std::string& what, double v, const Range& r);

// --- phantom, demo ---
constexpr Range kPhantomDims{8, 2048, false, false, "voxels", true};
constexpr Range kPhantomSpacing{0, 100, true, false, "mm"};
constexpr Range kPhantomNoise{0, 1000, false, false, "HU"};
constexpr Range kPhantomBias{-1, 1, true, true};
constexpr Range kPhantomContrast{0, 100, true, false};
constexpr Range kPhantomSupersample{1, 8, false, false, "", true};

// --- info, study ---
constexpr Range kAlignTolerance{0, 1000, false, false, "mm"};

// --- classify ---
constexpr Range kClasses{1, 16, false, false, "", true};
constexpr Range kStrength{0, 100};  ///< prior weighting: at most 1 (classify checks)
constexpr Range kMaxIterations{1, 100000, false, false, "", true};
constexpr Range kTolerance{0, 1};
constexpr Range kInitSubsample{100, 1e9, false, false, "voxels", true};
constexpr Range kInitRestarts{1, 100, false, false, "", true};
constexpr Range kInitChannel{0, 8, false, false, "", true};  ///< 1-based; 0: the best
constexpr Range kBiasOrder{1, 4, false, false, "", true};    ///< VF_BIAS_MAX_ORDER
constexpr Range kOutlierTail{1e-9, 0.5};                     ///< chi-square tail of kappa
constexpr Range kOutlierMargin{-3, 5};                       ///< in the brightest tissue class's sd

// --- surfaces ---
constexpr Range kSurfaceIso{0, 1, true, true};  ///< of a probability
constexpr Range kSurfaceOpacity{0, 1};
constexpr Range kSimplify{0, 1000, false, false, "mm"};

// --- render ---
constexpr Range kImageSide{1, 16384, false, false, "pixels", true};
constexpr Range kAzimuth{-1e6, 1e6, false, false, "degrees"};
constexpr Range kElevation{-90, 90, false, false, "degrees"};
constexpr Range kFov{0, 180, true, true, "degrees"};
constexpr Range kZoom{0.001, 1000};
constexpr Range kDistance{0, 1e7, true, false, "mm"};
constexpr Range kStep{0.01, 100, false, false, "voxels"};
constexpr Range kRenderIso{0, 1, true, true};
constexpr Range kDepthCue{0, 1};
constexpr Range kAttenuation{0, 1e6};
constexpr Range kPosition{-1e7, 1e7, false, false, "mm"};  ///< eye, target, point lights
constexpr Range kFitRadius{0, 1e7, true, false, "mm"};     ///< a camera's fitted sphere
constexpr Range kDirection{-1e7, 1e7};                     ///< light directions, up vectors
constexpr Range kUnit{0, 1};                               ///< colours, opacities, weights' parts
constexpr Range kCoefficient{0, 1000};                     ///< ka, kd, ks
constexpr Range kShininess{0, 10000, true, false};
constexpr Range kHybridGradient{0, 1e9, true, false, "per mm"};
constexpr Range kRefLength{0, 1e6, true, false, "mm"};
constexpr Range kAlpha{0, 1, true, false};             ///< early-termination and depth thresholds
constexpr Range kWeight{0, 1e9};                       ///< fixed MPP weights (normalised to sum 1)
constexpr Range kIndex{0, 7, false, false, "", true};  ///< a fixed OPP choice (8 slots)
constexpr Range kTurntable{1, 3600, false, false, "frames", true};
constexpr Range kClassSlope{0, 1e6, true, false, "per voxel"};
constexpr Range kIsoSteps{0, 16, false, false, "", true};

}  // namespace voxfuse::limits
