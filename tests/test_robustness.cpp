// Every subcommand fed hostile input, as a careful user or an attacker would: each numeric
// option of each subcommand (found in its --help) set to NaN, +-inf, 0, negative, huge and
// tiny values must give status 0 with a valid output or status 1 with one line, never a
// signal and never more than a few seconds; and one regression test per fault of that kind
// found before (silent wrong data, crashes, kills and hangs, unclear answers).
#include <gtest/gtest.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <functional>
#include <iterator>
#include <nlohmann/json.hpp>
#include <regex>
#include <sstream>
#include <string>

#include "test_util.hpp"
#include "voxfuse/io.hpp"
#include "voxfuse/study.hpp"

namespace fs = std::filesystem;
using namespace voxfuse;

namespace {

struct CliRun {
  int status = -1;  // exit status; 128 + N for signal N; 124 for a timeout
  std::string out, err;
  double seconds = 0;
};

// Runs `voxfuse ARGS` in dir (so relative outputs land there) under a time limit, capturing
// stdout and stderr apart.
CliRun cli(const std::string& dir, const std::string& args, int limit_s = 120,
           const std::string& env = "") {
  const std::string o = dir + "/stdout.txt", e = dir + "/stderr.txt";
  const std::string cmd = "cd '" + dir + "' && " + env + " timeout -k 5 " +
                          std::to_string(limit_s) + " " + VOXFUSE_CLI + " " + args + " > " + o +
                          " 2> " + e;
  const auto t0 = std::chrono::steady_clock::now();
  const int w = std::system(cmd.c_str());
  CliRun r;
  r.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  r.status = WIFEXITED(w) ? WEXITSTATUS(w) : WIFSIGNALED(w) ? 128 + WTERMSIG(w) : -1;
  std::ifstream so(o), se(e);
  r.out.assign(std::istreambuf_iterator<char>(so), std::istreambuf_iterator<char>());
  r.err.assign(std::istreambuf_iterator<char>(se), std::istreambuf_iterator<char>());
  return r;
}

// stderr's lines that are neither warnings nor progress.
std::vector<std::string> error_lines(const std::string& err) {
  std::vector<std::string> out;
  std::istringstream in(err);
  for (std::string line; std::getline(in, line);)
    if (!line.empty() && line.rfind("voxfuse: warning:", 0) != 0) out.push_back(line);
  return out;
}

// Status 1 with exactly one "voxfuse: error: ..." line holding every part.
::testing::AssertionResult one_line_error(const CliRun& r, const std::vector<std::string>& parts) {
  const auto lines = error_lines(r.err);
  if (r.status != 1)
    return ::testing::AssertionFailure() << "status " << r.status << ", stderr: " << r.err;
  if (lines.size() != 1 || lines[0].rfind("voxfuse: error: ", 0) != 0)
    return ::testing::AssertionFailure() << "not one error line: " << r.err;
  for (const auto& p : parts)
    if (lines[0].find(p) == std::string::npos)
      return ::testing::AssertionFailure() << "'" << p << "' not in: " << lines[0];
  return ::testing::AssertionSuccess();
}

// A small phantom, its classification, shared by the tests of this file (made once).
struct Fixture {
  std::string dir, ph, cl;
};
const Fixture& fixture() {
  static const Fixture f = [] {
    Fixture x;
    // One per process: CTest runs the tests of this file side by side.
    x.dir = std::string(VOXFUSE_TEST_TMP) + "/robustness_fixture_" + std::to_string(getpid());
    fs::remove_all(x.dir);
    fs::create_directories(x.dir);
    x.ph = x.dir + "/ph";
    x.cl = x.dir + "/cl";
    const CliRun a = cli(x.dir, "-q phantom --dims 16 16 16 --supersample 1 -o ph");
    const CliRun b =
        cli(x.dir,
            "-q classify ph/unenhanced.nii.gz ph/excretory.nii.gz --mask ph/mask.nii.gz "
            "--classes 3 -o cl");
    if (a.status != 0 || b.status != 0) ADD_FAILURE() << "fixture: " << a.err << b.err;
    return x;
  }();
  return f;
}

// --- The property test ---------------------------------------------------------------------

struct NumericOption {
  std::string name;
  int count = 1;  // values it takes
  bool integer = false;
};

// The numeric options of `voxfuse SUB --help`: "--step FLOAT", "--dims [INT,INT,INT]",
// "--size INT=[512,512] x 2", "--seed UINT".
std::vector<NumericOption> numeric_options(const std::string& sub) {
  // Its own folder: CTest runs the subcommands' instances side by side, and a shared
  // stdout.txt was read empty once while another instance truncated it.
  const std::string dir =
      std::string(VOXFUSE_TEST_TMP) + "/help_" + sub + "_" + std::to_string(getpid());
  fs::create_directories(dir);
  const CliRun r = cli(dir, sub + " --help");
  std::vector<NumericOption> out;
  const std::regex line(
      R"(^\s+(?:-\w,)?(--[\w-]+)\s+(\[?)((?:UINT|INT|FLOAT)(?:,(?:UINT|INT|FLOAT))*)\]?(.*)$)");
  std::istringstream in(r.out);
  for (std::string l; std::getline(in, l);) {
    std::smatch m;
    if (!std::regex_match(l, m, line)) continue;
    NumericOption o;
    o.name = m[1];
    const std::string types = m[3];
    o.count = int(std::count(types.begin(), types.end(), ',')) + 1;
    std::smatch x;
    const std::string rest = m[4];
    if (std::regex_search(rest, x, std::regex(R"(\sx\s(\d+))"))) o.count = std::stoi(x[1]);
    o.integer = types.find("INT") != std::string::npos;
    out.push_back(o);
  }
  return out;
}

// The command line a subcommand is tried with, on the fixture; outputs go to "out".
std::string base_command(const std::string& sub) {
  const Fixture& f = fixture();
  if (sub == "info") return "info " + f.ph + "/unenhanced.nii.gz " + f.ph + "/excretory.nii.gz";
  if (sub == "phantom") return "phantom --dims 12 12 12 --supersample 1 -o out";
  if (sub == "demo") return "demo --dims 12 12 12 --supersample 1 -o out";
  if (sub == "classify")
    return "classify " + f.ph + "/unenhanced.nii.gz " + f.ph + "/excretory.nii.gz --mask " + f.ph +
           "/mask.nii.gz --classes 3 -o out";
  if (sub == "surfaces") return "surfaces " + f.cl + " -o out";
  return "render " + f.ph + "/unenhanced.nii.gz " + f.ph +
         "/excretory.nii.gz --size 24 20 -o out.png";
}

// A succeeded run left a valid output: no temporary, and a readable image without NaN.
void expect_valid_output(const std::string& sub, const std::string& dir) {
  EXPECT_TRUE(test::leftover_temporaries(dir).empty());
  if (sub == "render") {
    Image im;
    ASSERT_NO_THROW(im = read_image(dir + "/out.png"));
    for (float v : im.rgba) ASSERT_TRUE(std::isfinite(v));
  } else if (sub != "info") {
    EXPECT_TRUE(fs::is_directory(dir + "/out")) << sub;
  }
}

class NumericOptions : public ::testing::TestWithParam<std::string> {};

TEST_P(NumericOptions, HostileValuesGiveAResultOrOneLine) {
  const std::string sub = GetParam();
  const auto options = numeric_options(sub);
  ASSERT_FALSE(options.empty()) << sub << " --help lists no numeric option";
  const std::vector<std::string> hostile = {"nan",  "inf",   "-inf",  "0",   "-1",
                                            "1e30", "-1e30", "1e-30", "2.5", "4294967297"};
  const std::string base = base_command(sub);
  size_t runs = 0;
  for (const auto& o : options) {
    // NaN always, and three more of the list picked by the option's name (the same every run).
    std::vector<std::string> values = {"nan"};
    size_t h = std::hash<std::string>{}(o.name);
    while (values.size() < 4) {
      const std::string& v = hostile[1 + h % (hostile.size() - 1)];
      if (std::find(values.begin(), values.end(), v) == values.end()) values.push_back(v);
      h = h * 6364136223846793005ull + 1442695040888963407ull;
    }
    for (const auto& v : values) {
      std::string arg = o.name;
      for (int k = 0; k < o.count; ++k) arg += " " + v;
      const std::string dir = test::scratch_dir() + "/" + o.name.substr(2) + "_" + v;
      fs::create_directories(dir);
      SCOPED_TRACE("voxfuse " + base + " " + arg);
      const CliRun r = cli(dir, "-q " + base + " " + arg, 60);
      ++runs;
      EXPECT_TRUE(r.status == 0 || r.status == 1) << "status " << r.status << ": " << r.err;
      EXPECT_LT(r.seconds, 30) << "took " << r.seconds << " s";
      if (r.status == 1) {
        EXPECT_TRUE(one_line_error(r, {}));
      }
      if (r.status == 0) expect_valid_output(sub, dir);
    }
  }
  RecordProperty("runs", int(runs));
}

INSTANTIATE_TEST_SUITE_P(EverySubcommand, NumericOptions,
                         ::testing::Values("info", "phantom", "classify", "demo", "surfaces",
                                           "render"));

}  // namespace

// --- Silent wrong data ---------------------------------------------------------------------

// NaN and inf voxels of a NIfTI channel: kept by the reader, counted by info, left out of
// classify's mask (and counted in report.json), empty space for render.
TEST(Robustness, NonFiniteNiftiVoxelsAreCountedEverywhere) {
  const std::string dir = test::scratch_dir();
  const Volume src = read_volume(fixture().ph + "/unenhanced.nii.gz");
  std::vector<float> v = src.to_float();
  for (size_t i = 0; i < 40; ++i) v[i * 37] = i % 2 ? NAN : INFINITY;
  write_nifti(dir + "/nan.nii.gz", Volume::from_float(src.grid, v));
  const CliRun info = cli(dir, "info nan.nii.gz");
  EXPECT_EQ(info.status, 0) << info.err;
  EXPECT_NE(info.out.find("(40 voxels NaN or inf, left out)"), std::string::npos) << info.out;
  const CliRun c = cli(dir, "-q classify nan.nii.gz --classes 3 -o cl");
  ASSERT_EQ(c.status, 0) << c.err;
  std::ifstream in(dir + "/cl/report.json");
  const auto j = nlohmann::json::parse(in);
  EXPECT_GT(j["excluded_nonfinite_voxels"].get<int64_t>(), 0);
  EXPECT_LE(j["excluded_nonfinite_voxels"].get<int64_t>(), 40);
  for (int k = 1; k <= 3; ++k)
    for (float p : read_volume(dir + "/cl/prob_" + std::to_string(k) + ".nii.gz").to_float())
      ASSERT_TRUE(std::isfinite(p));
  const CliRun r = cli(dir, "-q render nan.nii.gz --size 32 32 -o r.png");
  ASSERT_EQ(r.status, 0) << r.err;
  for (float x : read_image(dir + "/r.png").rgba) ASSERT_TRUE(std::isfinite(x));
  const CliRun all = cli(dir, "info " + fixture().ph + "/unenhanced.nii.gz");
  EXPECT_EQ(all.out.find("NaN"), std::string::npos) << "no count where there is none";
}

// A second classify into the same folder with fewer classes: the earlier maps are removed,
// report.json lists exactly this run's, and every reader of the folder takes those.
TEST(Robustness, ARunsOutputsAreExactlyItsOwn) {
  const std::string dir = test::scratch_dir();
  const std::string in = fixture().ph + "/unenhanced.nii.gz " + fixture().ph +
                         "/excretory.nii.gz --mask " + fixture().ph + "/mask.nii.gz";
  const CliRun first = cli(dir, "-q classify " + in + " --classes 5 -o cl");
  ASSERT_EQ(first.status, 0) << first.err;
  ASSERT_TRUE(fs::exists(dir + "/cl/prob_5.nii.gz"));
  const CliRun second = cli(dir, "-q classify " + in + " --classes 2 -o cl");
  ASSERT_EQ(second.status, 0) << second.err;
  EXPECT_NE(second.err.find("removed 3 map(s) of an earlier run"), std::string::npos) << second.err;
  for (int k = 3; k <= 5; ++k)
    EXPECT_FALSE(fs::exists(dir + "/cl/prob_" + std::to_string(k) + ".nii.gz"));
  std::ifstream rep(dir + "/cl/report.json");
  const auto j = nlohmann::json::parse(rep);
  EXPECT_EQ(j["outputs"]["probabilities"].size(), 2u);
  // A map put there by hand is not taken: the manifest says which maps are the run's.
  fs::copy_file(dir + "/cl/prob_1.nii.gz", dir + "/cl/prob_7.nii.gz");
  EXPECT_EQ(probability_files(dir + "/cl").size(), 2u);
  const CliRun s = cli(dir, "-q surfaces cl -o meshes");
  ASSERT_EQ(s.status, 0) << s.err;
  EXPECT_TRUE(fs::exists(dir + "/meshes/2.ply"));
  EXPECT_FALSE(fs::exists(dir + "/meshes/7.ply"));
  // A listed map that is missing is an error naming it.
  fs::remove(dir + "/cl/prob_2.nii.gz");
  EXPECT_TRUE(one_line_error(cli(dir, "-q render --probs cl -o r.png"),
                             {"prob_2.nii.gz", "listed in", "missing"}));
}

// Outputs keep the input's xform codes (here MNI sform, aligned qform).
TEST(Robustness, OutputsKeepTheInputsXformCodes) {
  const std::string dir = test::scratch_dir();
  Volume v = read_volume(fixture().ph + "/unenhanced.nii.gz");
  v.grid.sform_code = 4;
  v.grid.qform_code = 2;
  write_nifti(dir + "/mni.nii.gz", v);
  ASSERT_EQ(cli(dir, "-q classify mni.nii.gz --classes 2 -o cl").status, 0);
  for (const char* f : {"labels.nii.gz", "prob_1.nii.gz"}) {
    const Volume out = read_volume(dir + "/cl/" + f);
    EXPECT_EQ(out.grid.sform_code, 4) << f;
    EXPECT_EQ(out.grid.qform_code, 2) << f;
    for (int k = 0; k < 16; ++k) EXPECT_NEAR(out.grid.affine[k], v.grid.affine[k], 1e-6);
  }
}

// --- Crashes, kills and hangs --------------------------------------------------------------

// Masks of 1 to 8 voxels classify or fail with one line (they crashed in the initialisation).
TEST(Robustness, TinyMasksClassifyOrFailWithOneLine) {
  const std::string dir = test::scratch_dir();
  Grid g;
  g.dims = {4, 4, 4};
  std::vector<float> one(64, 0.0f), five(64, 0.0f), cube(8, 0.0f);
  one[21] = 3;
  for (int i : {3, 9, 20, 33, 50}) five[size_t(i)] = float(i);
  write_nifti(dir + "/one.nii.gz", Volume::from_float(g, one));
  write_nifti(dir + "/five.nii.gz", Volume::from_float(g, five));
  g.dims = {2, 2, 2};
  for (size_t i = 0; i < 8; ++i) cube[i] = 1.0f + float(i % 3);
  write_nifti(dir + "/cube.nii.gz", Volume::from_float(g, cube));
  EXPECT_TRUE(one_line_error(cli(dir, "-q classify one.nii.gz --classes 1 -o a"),
                             {"the mask holds 1 voxel", "too few for 1 class"}));
  for (const char* k : {"1", "2", "3", "auto"}) {
    SCOPED_TRACE(k);
    for (const char* f : {"five.nii.gz", "cube.nii.gz"}) {
      const CliRun r = cli(dir, std::string("-q classify ") + f + " --classes " + k + " -o b");
      EXPECT_TRUE(r.status == 0 || one_line_error(r, {"too few"})) << f << ": " << r.err;
    }
  }
  const CliRun a = cli(dir, "-q classify cube.nii.gz --classes auto -o c");
  ASSERT_EQ(a.status, 0) << a.err;
  std::ifstream in(dir + "/c/report.json");
  EXPECT_LE(nlohmann::json::parse(in)["classes"].get<int>(), 4);  // 8 voxels, 2 per class
}

// Jobs too big for the machine are refused up front with both sizes, not killed later.
TEST(Robustness, JobsThatDoNotFitAreRefusedUpFront) {
  const std::string dir = test::scratch_dir();
  CliRun r = cli(dir, "-q phantom --dims 1024 1024 1024 -o big", 60);
  EXPECT_TRUE(one_line_error(
      r, {"phantom 1024x1024x1024", "needs about 40.0 GiB of host memory", "available"}));
  EXPECT_LT(r.seconds, 10);
  EXPECT_FALSE(fs::exists(dir + "/big"));
  const std::string in = fixture().ph + "/unenhanced.nii.gz";
  r = cli(dir, "-q classify " + in + " --classes 3 -o cl", 60, "VOXFUSE_FAULT_HOST_MEMORY=20000");
  EXPECT_TRUE(one_line_error(r, {"needs about", "of host memory", "available"}));
  r = cli(dir, "-q render " + in + " -o r.png", 60, "VOXFUSE_FAULT_HOST_MEMORY=20000");
  EXPECT_TRUE(one_line_error(r, {"needs about"}));
  EXPECT_FALSE(fs::exists(dir + "/r.png"));
}

// Every loop is bounded by its work: a step too small to finish is refused, the smallest
// accepted one finishes.
TEST(Robustness, RenderStepIsBounded) {
  const std::string dir = test::scratch_dir();
  const std::string in = fixture().ph + "/unenhanced.nii.gz";
  EXPECT_TRUE(one_line_error(cli(dir, "render " + in + " --step 1e-9 -o r.png", 30),
                             {"--step", "1e-09", "[0.01, 100] voxels"}));
  const CliRun r = cli(dir, "-q render " + in + " --step 0.01 --size 16 16 -o r.png", 60);
  EXPECT_EQ(r.status, 0) << r.err;
}

// --- Unclear answers -----------------------------------------------------------------------

// Numbers outside their documented range name the option and the range, and nothing runs.
TEST(Robustness, OutOfRangeNumbersNameTheOptionAndTheRange) {
  const std::string dir = test::scratch_dir();
  const Fixture& f = fixture();
  const std::string ch = f.ph + "/unenhanced.nii.gz";
  const std::vector<std::pair<std::string, std::vector<std::string>>> cases = {
      {"classify " + ch + " --classes 0", {"--classes", "[1, 16]"}},
      {"classify " + ch + " --classes -3", {"--classes", "[1, 16]"}},
      {"classify " + ch + " --max-iter 0", {"--max-iter", "0 is outside"}},
      {"classify " + ch + " --tol -1", {"--tol", "-1 is outside [0, 1]"}},
      {"render " + ch + " --depth-cue 2", {"--depth-cue", "2 is outside [0, 1]"}},
      {"render " + ch + " --azimuth nan", {"--azimuth", "not a finite number"}},
      {"render " + ch + " --elevation inf", {"--elevation", "not a finite number"}},
      {"render " + ch + " --turntable 0", {"--turntable", "0 is outside"}},
      {"render --probs " + f.cl + " --material unknown=1,0,0,0.5 -o r.png",
       {"--material unknown", "no probability volume of that name", "1, 2, 3"}},
      {"surfaces " + f.cl + " --iso -1", {"--iso", "(0, 1)"}},
      {"info " + ch + " --tolerance -1", {"--tolerance", "[0, 1000] mm"}},
  };
  for (const auto& [args, parts] : cases) {
    SCOPED_TRACE(args);
    const CliRun r = cli(dir, "-q " + args, 30);
    EXPECT_TRUE(one_line_error(r, parts));
    EXPECT_LT(r.seconds, 10);
    EXPECT_FALSE(fs::exists(dir + "/r.png"));
  }
}

// Scene files: every number is checked against the same ranges, naming its JSON path.
TEST(Robustness, SceneNumbersAreCheckedWithTheirPath) {
  const std::string dir = test::scratch_dir();
  const std::string obj = R"({"objects": [{"file": ")" + fixture().ph +
                          R"(/unenhanced.nii.gz"}], "fusion": {"method": "PF-OPP"})";
  const std::vector<std::pair<std::string, std::string>> cases = {
      {R"("preferences": {"step": 1e-9})",
       "clusters[0].preferences.step: 1e-09 is outside [0.01, 100] voxels"},
      {R"("camera": {"azimuth": 1e300})", "clusters[0].camera.azimuth: 1e+300 is outside"},
      {R"("camera": {"elevation": 95})", "clusters[0].camera.elevation: 95 is outside [-90, 90]"},
      {R"("lights": [{"direction": [0, 0, 1], "colour": [-1, 0, 0]}])",
       "clusters[0].lights[0].colour[0]: -1 is outside [0, 1000]"},
      {R"("shading": {"shininess": 1e40})", "clusters[0].shading.shininess: 1e+40 is outside"},
  };
  for (const auto& [extra, want] : cases) {
    SCOPED_TRACE(extra);
    std::ofstream(dir + "/scene.json") << R"({"clusters": [)" << obj << ", " << extra << "}]}";
    const CliRun r = cli(dir, "-q render scene.json -o r.png", 30);
    EXPECT_TRUE(one_line_error(r, {"scene.json: " + want}));
    EXPECT_FALSE(fs::exists(dir + "/r.png"));
  }
}

// A file whose affine cannot map voxels to the world is refused by every command, by name.
TEST(Robustness, SingularAffinesAreRefusedNamingTheFile) {
  const std::string dir = test::scratch_dir();
  Volume v = read_volume(fixture().ph + "/unenhanced.nii.gz");
  v.grid.affine[0] = v.grid.affine[5] = v.grid.affine[10] = 0;
  v.grid.sform_code = 1, v.grid.qform_code = 0;
  write_nifti(dir + "/flat.nii.gz", v);
  for (const char* cmd :
       {"info flat.nii.gz", "classify flat.nii.gz -o cl", "render flat.nii.gz -o r.png"}) {
    SCOPED_TRACE(cmd);
    EXPECT_TRUE(one_line_error(cli(dir, std::string("-q ") + cmd, 30),
                               {"error: flat.nii.gz: ", "is singular"}));
  }
  EXPECT_FALSE(fs::exists(dir + "/cl"));
}
