// Device layer: listing, selection, OpenCL error naming, build failures, program cache.
#include <gtest/gtest.h>
#include <sys/wait.h>

#include <algorithm>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <iterator>

#include "cli_test_util.hpp"
#include "core/test_hooks.hpp"
#include "test_util.hpp"
#include "voxfuse/device.hpp"
#include "voxfuse/errors.hpp"
#include "voxfuse/program_cache.hpp"

namespace fs = std::filesystem;
using namespace voxfuse;

namespace {

const char* kAddSource = R"CL(
__kernel void add_one(__global float* v) { v[get_global_id(0)] += 1.0f; }
)CL";

// Runs add_one from p on 64 floats and checks every result: proves a program really works.
void expect_program_runs(Device& d, cl::Program p) {
  std::vector<float> v(64);
  for (size_t i = 0; i < v.size(); ++i) v[i] = float(i);
  cl::Buffer b = d.buffer(CL_MEM_READ_WRITE | CL_MEM_COPY_HOST_PTR, v.size() * 4, "test", v.data());
  cl::Kernel k(p, "add_one");
  k.setArg(0, b);
  d.queue().enqueueNDRangeKernel(k, cl::NullRange, cl::NDRange(v.size()));
  d.queue().enqueueReadBuffer(b, CL_TRUE, 0, v.size() * 4, v.data());
  for (size_t i = 0; i < v.size(); ++i) ASSERT_EQ(v[i], float(i) + 1) << "element " << i;
}

using voxfuse::test::CliOutcome;
// `ENV... voxfuse ARGS`, stdout and stderr apart.
CliOutcome run_cli(const std::string& dir, const std::string& env, const std::string& args) {
  return voxfuse::test::run_cli(dir, args, env);
}

size_t line_count(const std::string& text) {
  return static_cast<size_t>(std::count(text.begin(), text.end(), '\n'));
}

}  // namespace

TEST(Device, ListsAtLeastOneDeviceWithLimits) {
  const auto devs = list_devices();
  ASSERT_FALSE(devs.empty()) << "PoCL should provide a CPU device";
  for (const auto& d : devs) {
    EXPECT_FALSE(d.name.empty());
    EXPECT_FALSE(d.platform.empty());
    EXPECT_GT(d.compute_units, 0u);
    EXPECT_GT(d.max_alloc_bytes, 0u);
    EXPECT_LE(d.max_alloc_bytes, d.global_mem_bytes);
  }
}

TEST(Device, SelectsByIndexTypeAndCaseInsensitiveSubstring) {
  const auto devs = list_devices();
  ASSERT_FALSE(devs.empty());
  EXPECT_EQ(select_device_index("0", devs), 0);
  // A substring of the platform name in another case picks a device of that platform.
  std::string frag = devs.back().platform.substr(0, 8);
  for (auto& c : frag) c = std::islower(c) ? std::toupper(c) : std::tolower(c);
  const int k = select_device_index(frag, devs);
  EXPECT_EQ(devs[k].platform, devs.back().platform.substr(0, devs[k].platform.size()));
  const bool has_cpu =
      std::any_of(devs.begin(), devs.end(), [](auto& d) { return d.type == "cpu"; });
  if (has_cpu) {
    EXPECT_EQ(devs[select_device_index("cpu", devs)].type, "cpu");
  }
}

TEST(Device, DefaultPrefersGpuThenCpu) {
  std::vector<DeviceInfo> fake(3);
  fake[0].index = 0;
  fake[0].type = "cpu";
  fake[0].name = "Some CPU";
  fake[0].platform = "X";
  fake[1].index = 1;
  fake[1].type = "cpu";
  fake[1].name = "pthread";
  fake[1].platform = "Portable Computing Language";
  fake[2].index = 2;
  fake[2].type = "gpu";
  fake[2].name = "Big GPU";
  fake[2].platform = "Y";
  unsetenv("VOXFUSE_DEVICE");
  EXPECT_EQ(select_device_index("", fake), 2);
  fake.pop_back();
  EXPECT_EQ(select_device_index("", fake), 1) << "PoCL CPU comes before another CPU";
  setenv("VOXFUSE_DEVICE", "some", 1);
  EXPECT_EQ(select_device_index("", fake), 0) << "$VOXFUSE_DEVICE is honoured";
  EXPECT_EQ(select_device_index("1", fake), 1) << "an explicit request beats the environment";
  unsetenv("VOXFUSE_DEVICE");
}

TEST(Device, UnmatchedRequestListsDevices) {
  const auto devs = list_devices();
  try {
    select_device_index("no-such-device-xyz", devs);
    FAIL() << "expected an error";
  } catch (const Error& e) {
    const std::string m = e.what();
    EXPECT_NE(m.find("no-such-device-xyz"), std::string::npos) << m;
    EXPECT_NE(m.find(devs[0].name), std::string::npos) << "lists the devices: " << m;
  }
  EXPECT_THROW(select_device_index("99", devs), Error);
}

namespace {

bool has_pocl_device() {
  for (const auto& d : list_devices())
    if (d.platform.find("Portable") != std::string::npos ||
        d.platform_version.find("PoCL") != std::string::npos)
      return true;
  return false;
}

bool contains(const std::string& text, const std::string& part) {
  return text.find(part) != std::string::npos;
}

}  // namespace

// A PoCL cache folder that cannot be created makes PoCL list no device: `voxfuse devices` and
// a command that opens the device say so, naming the folder, instead of "no device found,
// install PoCL". The folder is the one PoCL picks: $POCL_CACHE_DIR, else
// $XDG_CACHE_HOME/pocl/kcache, else $HOME/.cache/pocl/kcache.
TEST(Device, UncreatablePoclCacheFolderIsNamed) {
  if (!has_pocl_device()) GTEST_SKIP() << "no PoCL device here";
  const std::string dir = test::scratch_dir(), file = dir + "/a-file";
  std::ofstream(file) << "not a folder";
  ASSERT_EQ(std::system((std::string(VOXFUSE_CLI) + " -q phantom --dims 16 16 16 -o " + dir +
                         "/ph > /dev/null")
                            .c_str()),
            0);
  const std::vector<std::pair<std::string, std::string>> cases = {
      {"POCL_CACHE_DIR=/proc/voxfuse-no-such", "/proc/voxfuse-no-such"},
      {"POCL_CACHE_DIR=" + file + "/x", file + "/x"},
      {"env -u POCL_CACHE_DIR XDG_CACHE_HOME=" + file, file + "/pocl/kcache"},
      {"env -u POCL_CACHE_DIR -u XDG_CACHE_HOME HOME=" + file, file + "/.cache/pocl/kcache"},
  };
  for (const auto& [env, folder] : cases) {
    for (const std::string& args :
         {std::string("devices"),
          "-q classify " + dir + "/ph/excretory.nii.gz --classes 3 -o " + dir + "/out"}) {
      const CliOutcome r = run_cli(dir, "VOXFUSE_CACHE_DIR=- " + env, args);
      EXPECT_EQ(r.code, 1) << env << " " << args << ": " << r.out << r.err;
      EXPECT_EQ(line_count(r.err), 1u) << env << " " << args << ": " << r.err;
      EXPECT_EQ(r.err.rfind("voxfuse: error: no OpenCL device found: PoCL cannot create its "
                            "cache folder " +
                                folder,
                            0),
                0u)
          << env << " " << args << ": " << r.err;
      EXPECT_TRUE(contains(r.err, "set POCL_CACHE_DIR to a writable folder")) << r.err;
    }
  }
  EXPECT_FALSE(fs::exists(dir + "/out"));
}

// A set but empty POCL_CACHE_DIR counts as unset (PoCL alone aborts on it, with status 134).
TEST(Device, EmptyPoclCacheDirIsUnset) {
  if (!has_pocl_device()) GTEST_SKIP() << "no PoCL device here";
  const std::string dir = test::scratch_dir();
  const CliOutcome r = run_cli(dir, "POCL_CACHE_DIR=", "devices");
  EXPECT_EQ(r.code, 0) << r.err;
  EXPECT_EQ(r.err, "");
  EXPECT_TRUE(contains(r.out, "[0]")) << r.out;
}

// An existing PoCL cache folder that takes no files (/proc, even for root) lets PoCL list its
// device but build nothing: `voxfuse devices` warns, and building a kernel (from source, or
// from voxfuse's cached binary) is one error naming the folder, not a bare build failure.
TEST(Device, UnwritablePoclCacheFolderIsNamedWhenBuilding) {
  if (!has_pocl_device()) GTEST_SKIP() << "no PoCL device here";
  if (std::FILE* f = std::fopen("/proc/voxfuse-probe", "w")) {
    std::fclose(f);
    GTEST_SKIP() << "/proc takes files here";
  }
  const std::string dir = test::scratch_dir();
  ASSERT_EQ(std::system((std::string(VOXFUSE_CLI) + " -q phantom --dims 16 16 16 -o " + dir +
                         "/ph > /dev/null")
                            .c_str()),
            0);
  const std::string classify =
      "-q classify " + dir + "/ph/excretory.nii.gz --classes 3 -o " + dir + "/out";
  const std::string expected = "PoCL's cache folder /proc (from $POCL_CACHE_DIR) is not writable (";
  CliOutcome r = run_cli(dir, "POCL_CACHE_DIR=/proc", "devices");
  EXPECT_EQ(r.code, 0) << r.err;
  EXPECT_EQ(r.err.rfind("voxfuse: warning: " + expected, 0), 0u) << r.err;
  EXPECT_TRUE(contains(r.err, "set POCL_CACHE_DIR to a writable folder")) << r.err;
  // From source, then from a binary in voxfuse's own cache (filled by a run with PoCL's).
  for (const std::string& cache : {std::string("-"), dir + "/vcache"}) {
    if (cache != "-") {
      r = run_cli(dir, "VOXFUSE_CACHE_DIR=" + cache, classify);
      ASSERT_EQ(r.code, 0) << r.err;
      fs::remove_all(dir + "/out");
    }
    r = run_cli(dir, "POCL_CACHE_DIR=/proc VOXFUSE_CACHE_DIR=" + cache, classify);
    EXPECT_EQ(r.code, 1) << cache << ": " << r.err;
    EXPECT_EQ(line_count(r.err), 1u) << cache << ": " << r.err;
    EXPECT_EQ(r.err.rfind("voxfuse: error: kernels/", 0), 0u) << cache << ": " << r.err;
    EXPECT_TRUE(contains(r.err, ": cannot build: " + expected)) << cache << ": " << r.err;
    EXPECT_TRUE(contains(r.err, "set POCL_CACHE_DIR to a writable folder")) << r.err;
  }
}

// voxfuse's own program cache ($VOXFUSE_CACHE_DIR, else $XDG_CACHE_HOME/voxfuse, else
// ~/.cache/voxfuse) in a folder that cannot be written: the command still succeeds, with one
// warning naming the folder and the variable to set (not one per program), and leaves no
// temporary entry.
TEST(ProgramCache, UnwritableFolderIsOneWarning) {
  const std::string dir = test::scratch_dir(), file = dir + "/a-file";
  std::ofstream(file) << "not a folder";
  fs::create_directories(dir + "/pocl");
  ASSERT_EQ(std::system((std::string(VOXFUSE_CLI) + " -q phantom --dims 16 16 16 -o " + dir +
                         "/ph > /dev/null")
                            .c_str()),
            0);
  const std::string pocl = "POCL_CACHE_DIR=" + dir + "/pocl";
  const std::vector<std::pair<std::string, std::string>> cases = {
      {pocl + " VOXFUSE_CACHE_DIR=" + file + "/cache", file + "/cache"},
      {pocl + " VOXFUSE_CACHE_DIR=" + file, file},
      {pocl + " VOXFUSE_CACHE_DIR=/proc", "/proc"},
      {pocl + " env -u VOXFUSE_CACHE_DIR XDG_CACHE_HOME=" + file, file + "/voxfuse"},
  };
  for (const auto& [env, folder] : cases) {
    fs::remove_all(dir + "/out");
    const CliOutcome r = run_cli(
        dir, env, "-q classify " + dir + "/ph/excretory.nii.gz --classes 3 -o " + dir + "/out");
    EXPECT_EQ(r.code, 0) << env << ": " << r.err;
    EXPECT_EQ(line_count(r.err), 1u) << env << ": " << r.err;
    EXPECT_EQ(
        r.err.rfind("voxfuse: warning: program cache folder " + folder + " is not writable", 0), 0u)
        << env << ": " << r.err;
    EXPECT_NE(r.err.find("set VOXFUSE_CACHE_DIR to a writable folder"), std::string::npos) << r.err;
    EXPECT_TRUE(fs::exists(dir + "/out")) << env;
  }
  EXPECT_EQ(test::leftover_temporaries(dir), std::vector<std::string>{});
}

// `voxfuse devices` with a request that matches nothing, from --device or $VOXFUSE_DEVICE:
// the listing, then select_device_index's error and status 1.
TEST(Device, DevicesCommandFailsOnUnmatchedRequest) {
  const std::string dir = test::scratch_dir();
  for (const auto& [env, args] : std::vector<std::pair<std::string, std::string>>{
           {"VOXFUSE_DEVICE=no-such-device-xyz", "devices"},
           {"env -u VOXFUSE_DEVICE", "devices --device no-such-device-xyz"},
           {"VOXFUSE_DEVICE=cpu", "devices --device no-such-device-xyz"}}) {
    const CliOutcome r = run_cli(dir, env, args);
    EXPECT_EQ(r.code, 1) << env << " " << args << ": " << r.out << r.err;
    EXPECT_EQ(line_count(r.err), 1u) << r.err;
    EXPECT_EQ(r.err.rfind("voxfuse: error: no OpenCL device matches \"no-such-device-xyz\"", 0), 0u)
        << env << " " << args << ": " << r.err;
  }
  // A request that matches, and none at all, still succeed.
  CliOutcome r = run_cli(dir, "VOXFUSE_DEVICE=0", "devices");
  EXPECT_EQ(r.code, 0) << r.err;
  EXPECT_NE(r.out.find("[0] (chosen)"), std::string::npos) << r.out;
  r = run_cli(dir, "env -u VOXFUSE_DEVICE", "devices");
  EXPECT_EQ(r.code, 0) << r.err;
  EXPECT_EQ(r.err, "");
}

TEST(Errors, NamesOpenClCodesSymbolically) {
  EXPECT_EQ(cl_error_name(CL_OUT_OF_RESOURCES), "CL_OUT_OF_RESOURCES");
  EXPECT_EQ(cl_error_name(-54), "CL_INVALID_WORK_GROUP_SIZE");
  EXPECT_EQ(cl_error_name(-12345), "CL_UNKNOWN_ERROR(-12345)");
}

TEST(Errors, FailingCallBecomesClErrorNamingCallAndCode) {
  auto d = Device::open();
  try {
    // A zero-sized buffer is invalid in OpenCL: the driver, not voxfuse, rejects it.
    cl_guard("making a test buffer",
             [&] { return cl::Buffer(d->context(), CL_MEM_READ_WRITE, 0); });
    FAIL() << "expected ClError";
  } catch (const ClError& e) {
    EXPECT_EQ(e.code(), CL_INVALID_BUFFER_SIZE);
    const std::string m = e.what();
    EXPECT_NE(m.find("clCreateBuffer"), std::string::npos) << m;
    EXPECT_NE(m.find("CL_INVALID_BUFFER_SIZE"), std::string::npos) << m;
    EXPECT_NE(m.find("making a test buffer"), std::string::npos) << m;
  }
}

TEST(Errors, OversizedBufferIsRefusedWithSizes) {
  auto d = Device::open();
  try {
    d->buffer(CL_MEM_READ_WRITE, d->info().max_alloc_bytes + 1, "a huge volume");
    FAIL() << "expected Error";
  } catch (const Error& e) {
    const std::string m = e.what();
    EXPECT_NE(m.find("a huge volume"), std::string::npos) << m;
    EXPECT_NE(m.find("MiB"), std::string::npos) << m;
  }
}

TEST(ProgramCache, SyntaxErrorReportsFileOptionsAndLog) {
  auto d = Device::open();
  ProgramCache cache(d->context(), d->device(), d->info(), "-");
  try {
    cache.get_source("broken.cl", "__kernel void f(__global float* v) { v[0] = undefined_x; }",
                     "-DVOXFUSE_TEST=1");
    FAIL() << "expected BuildError";
  } catch (const BuildError& e) {
    const std::string m = e.what();
    EXPECT_NE(m.find("broken.cl"), std::string::npos) << m;
    EXPECT_NE(m.find("-DVOXFUSE_TEST=1"), std::string::npos) << m;
    EXPECT_NE(e.log().find("undefined_x"), std::string::npos) << "build log: " << e.log();
  }
}

TEST(ProgramCache, SecondBuildComesFromDiskThenMemory) {
  auto d = Device::open();
  const std::string dir = test::scratch_dir();
  {
    ProgramCache cold(d->context(), d->device(), d->info(), dir);
    expect_program_runs(*d, cold.get_source("add.cl", kAddSource));
    EXPECT_EQ(cold.last_source(), ProgramSource::Compiled);
    EXPECT_TRUE(fs::exists(cold.entry_path(kAddSource, ""))) << "binary stored on disk";
    cold.get_source("add.cl", kAddSource);
    EXPECT_EQ(cold.last_source(), ProgramSource::Memory);
  }
  ProgramCache warm(d->context(), d->device(), d->info(), dir);
  expect_program_runs(*d, warm.get_source("add.cl", kAddSource));
  EXPECT_EQ(warm.last_source(), ProgramSource::Disk);
  // Other options are another entry.
  warm.get_source("add.cl", kAddSource, "-DOTHER=1");
  EXPECT_EQ(warm.last_source(), ProgramSource::Compiled);
}

TEST(ProgramCache, CorruptEntryIsRebuiltWithWarning) {
  auto d = Device::open();
  const std::string dir = test::scratch_dir();
  std::string path;
  {
    ProgramCache c(d->context(), d->device(), d->info(), dir);
    c.get_source("add.cl", kAddSource);
    path = c.entry_path(kAddSource, "");
  }
  // Flip bytes in the middle of the stored binary.
  {
    std::fstream f(path, std::ios::in | std::ios::out | std::ios::binary);
    f.seekp(static_cast<std::streamoff>(fs::file_size(path) / 2));
    f.write("\xde\xad\xbe\xef", 4);
  }
  ProgramCache c(d->context(), d->device(), d->info(), dir);
  testing::internal::CaptureStderr();
  cl::Program p = c.get_source("add.cl", kAddSource);
  const std::string err = testing::internal::GetCapturedStderr();
  EXPECT_EQ(c.last_source(), ProgramSource::Compiled);
  EXPECT_NE(err.find("corrupt"), std::string::npos) << err;
  EXPECT_NE(err.find(path), std::string::npos) << err;
  expect_program_runs(*d, p);
  // The entry was rewritten and is good again.
  ProgramCache again(d->context(), d->device(), d->info(), dir);
  again.get_source("add.cl", kAddSource);
  EXPECT_EQ(again.last_source(), ProgramSource::Disk);
}

TEST(ProgramCache, StaleEntryForOtherSourceIsNotUsed) {
  auto d = Device::open();
  const std::string dir = test::scratch_dir();
  const std::string other = std::string(kAddSource) + "\n// changed\n";
  ProgramCache c(d->context(), d->device(), d->info(), dir);
  c.get_source("add.cl", kAddSource);
  // Put A's entry where B's would be: the stored key no longer matches.
  fs::copy_file(c.entry_path(kAddSource, ""), c.entry_path(other, ""));
  ProgramCache fresh(d->context(), d->device(), d->info(), dir);
  testing::internal::CaptureStderr();
  fresh.get_source("add.cl", other);
  const std::string err = testing::internal::GetCapturedStderr();
  EXPECT_EQ(fresh.last_source(), ProgramSource::Compiled);
  EXPECT_NE(err.find("stale"), std::string::npos) << err;
}

TEST(Kernels, EmbeddedSourcesExpandIncludes) {
  const std::string s = kernel_source("slices.cl");
  EXPECT_NE(s.find("slices_colour"), std::string::npos);
  EXPECT_NE(s.find("vf_trilinear"), std::string::npos) << "common/trilinear.h expanded";
  EXPECT_EQ(s.find("#include \"common/"), std::string::npos);
  EXPECT_THROW(kernel_source("no_such_kernel.cl"), Error);
}

TEST(Kernels, KernelDirOverrideReadsFromDisk) {
  const std::string dir = test::scratch_dir();
  fs::create_directories(dir + "/common");
  std::ofstream(dir + "/common/x.h") << "#define VALUE 41\n";
  std::ofstream(dir + "/k.cl") << "#include \"common/x.h\"\n__kernel void k() {}\n";
  setenv("VOXFUSE_KERNEL_DIR", dir.c_str(), 1);
  const std::string s = kernel_source("k.cl");
  unsetenv("VOXFUSE_KERNEL_DIR");
  EXPECT_NE(s.find("#define VALUE 41"), std::string::npos) << s;
}

// ---- Device faults: refused work groups (injected: PoCL never refuses one) and memory ----
namespace {

// Switches injection off whatever a test leaves behind.
struct FaultGuard {
  ~FaultGuard() { inject_launch_faults(0, 0, 0); }
};

cl::Program add_program(Device& d) {
  cl::Program p(d.context(), kAddSource);
  p.build();
  return p;
}

}  // namespace

TEST(LaunchFaults, RefusedGroupIsHalvedUntilItRuns) {
  auto d = Device::open();
  FaultGuard guard;
  for (int code : {CL_OUT_OF_RESOURCES, CL_INVALID_WORK_GROUP_SIZE}) {
    std::vector<float> v(64, 1.0f);
    cl::Buffer b =
        d->buffer(CL_MEM_READ_WRITE | CL_MEM_COPY_HOST_PTR, v.size() * 4, "test", v.data());
    cl::Program p = add_program(*d);
    cl::Kernel k(p, "add_one");
    k.setArg(0, b);
    // Groups above 16 items fail twice: 64 and 32 are refused, 16 runs.
    inject_launch_faults(2, 16, code);
    const cl::NDRange used = d->launch(k, cl::NDRange(64), cl::NDRange(64), "kernel add_one");
    EXPECT_EQ(injected_launch_faults(), 2) << cl_error_name(code);
    ASSERT_EQ(used.dimensions(), 1u);
    EXPECT_EQ(used[0], 16u);
    d->queue().enqueueReadBuffer(b, CL_TRUE, 0, v.size() * 4, v.data());
    for (size_t i = 0; i < v.size(); ++i) ASSERT_EQ(v[i], 2.0f) << "element " << i;
  }
}

TEST(LaunchFaults, TwoDimensionalGroupsHalveEachSideAndDriverChoiceFallsBack) {
  auto d = Device::open();
  FaultGuard guard;
  cl::Program p = add_program(*d);
  cl::Kernel k(p, "add_one");
  cl::Buffer b = d->buffer(CL_MEM_READ_WRITE, 64 * 4, "test");
  d->queue().enqueueFillBuffer(b, 0.0f, 0, 64 * 4);
  k.setArg(0, b);
  inject_launch_faults(1, 1, CL_OUT_OF_RESOURCES);
  // The driver's choice refused: an explicit power-of-two group of at most 64 follows.
  const cl::NDRange used = d->launch(k, cl::NDRange(48), cl::NullRange, "kernel add_one");
  ASSERT_EQ(used.dimensions(), 1u);
  EXPECT_EQ(used[0], 16u);  // 64, 32 do not divide 48
  EXPECT_EQ(injected_launch_faults(), 1);
  std::vector<float> v(64);
  d->queue().enqueueReadBuffer(b, CL_TRUE, 0, v.size() * 4, v.data());
  for (size_t i = 0; i < 64; ++i) ASSERT_EQ(v[i], i < 48 ? 1.0f : 0.0f) << "element " << i;
}

TEST(LaunchFaults, EveryGroupRefusedIsAClearErrorWithTheSizesTried) {
  auto d = Device::open();
  FaultGuard guard;
  cl::Program p = add_program(*d);
  cl::Kernel k(p, "add_one");
  cl::Buffer b = d->buffer(CL_MEM_READ_WRITE, 64 * 4, "test");
  k.setArg(0, b);
  inject_launch_faults(1000, 0, CL_INVALID_WORK_GROUP_SIZE);
  const std::string m =
      test::error_of([&] { d->launch(k, cl::NDRange(8, 8), cl::NDRange(8, 8), "kernel add_one"); });
  EXPECT_NE(m.find("kernel add_one"), std::string::npos) << m;
  EXPECT_NE(m.find("refused every work-group size (8x8, 4x4, 2x2, 1x1"), std::string::npos) << m;
  EXPECT_NE(m.find("CL_INVALID_WORK_GROUP_SIZE"), std::string::npos) << m;
  EXPECT_EQ(injected_launch_faults(), 4);
}

TEST(LaunchFaults, OtherCodesAreNotRetried) {
  auto d = Device::open();
  FaultGuard guard;
  cl::Program p = add_program(*d);
  cl::Kernel k(p, "add_one");
  cl::Buffer b = d->buffer(CL_MEM_READ_WRITE, 64 * 4, "test");
  k.setArg(0, b);
  inject_launch_faults(5, 0, CL_INVALID_KERNEL_ARGS);
  try {
    d->launch(k, cl::NDRange(64), cl::NDRange(64), "kernel add_one");
    FAIL() << "expected ClError";
  } catch (const ClError& e) {
    EXPECT_EQ(e.code(), CL_INVALID_KERNEL_ARGS);
  }
  EXPECT_EQ(injected_launch_faults(), 1);
}

TEST(LaunchFaults, AdaptiveLaunchRebuildsWithHalfTheGroupOrStopsAtItsMinimum) {
  auto d = Device::open();
  FaultGuard guard;
  std::vector<size_t> calls;
  inject_launch_faults(2, 8, CL_OUT_OF_RESOURCES);
  EXPECT_EQ(d->launch_adaptive(32, "kernel k", [&](size_t g) { calls.push_back(g); }), 8u);
  EXPECT_EQ(calls, std::vector<size_t>({8}));  // 32 and 16 never reached the driver
  // A kernel that needs its group (min_group = group) fails at once with a clear message.
  inject_launch_faults(1, 0, CL_OUT_OF_RESOURCES);
  calls.clear();
  const std::string m = test::error_of([&] {
    d->launch_adaptive(
        64, "kernel mc_block_sums", [&](size_t g) { calls.push_back(g); }, 64);
  });
  EXPECT_TRUE(calls.empty());
  EXPECT_NE(m.find("kernel mc_block_sums"), std::string::npos) << m;
  EXPECT_NE(m.find("work group of 64 items that the kernel needs"), std::string::npos) << m;
  EXPECT_NE(m.find("CL_OUT_OF_RESOURCES"), std::string::npos) << m;
}

TEST(DeviceMemory, StageLargerThanTheDeviceIsRefusedWithSizesBeforeAllocating) {
  auto d = Device::open();
  limit_memory(*d, 64ull << 20, 100ull << 20);  // 64 MiB per buffer, 100 MiB in all
  EXPECT_EQ(d->info().max_alloc_bytes, 64ull << 20);
  std::string m = test::error_of([&] {
    d->require_memory("classify", {{"EM channel planes", 80ull << 20}});
  });
  EXPECT_NE(m.find("classify: EM channel planes needs 80.0 MiB in one buffer"), std::string::npos)
      << m;
  EXPECT_NE(m.find("at most 64.0 MiB per allocation"), std::string::npos) << m;
  m = test::error_of([&] {
    d->require_memory("render", {{"a", 60ull << 20}, {"b", 50ull << 20}});
  });
  EXPECT_NE(m.find("render: needs 110.0 MiB of device memory in 2 buffers"), std::string::npos)
      << m;
  EXPECT_NE(m.find("has 100.0 MiB"), std::string::npos) << m;
  EXPECT_EQ(test::error_of([&] { d->require_memory("ok", {{"a", 60ull << 20}}); }), "");
  // Device::buffer honours the same limit.
  m = test::error_of([&] { d->buffer(CL_MEM_READ_WRITE, 65ull << 20, "a big buffer"); });
  EXPECT_NE(m.find("a big buffer needs 65.0 MiB"), std::string::npos) << m;
}

// End to end: a kernel that fails to build ($VOXFUSE_KERNEL_DIR with a broken em_estep.cl)
// makes the CLI exit non-zero with the file on the error line and the build log after it.
TEST(ProgramCache, CommandLineShowsTheBuildLog) {
  const std::string dir = test::scratch_dir(), cli = VOXFUSE_CLI;
  fs::copy(std::string(VOXFUSE_SOURCE_DIR) + "/kernels", dir + "/kernels",
           fs::copy_options::recursive);
  std::ofstream(dir + "/kernels/em_estep.cl", std::ios::app) << "\nint broken_here = ;\n";
  ASSERT_EQ(
      std::system((cli + " phantom -q --dims 24 20 28 -o " + dir + "/ph > /dev/null").c_str()), 0);
  const std::string cmd = "VOXFUSE_KERNEL_DIR=" + dir + "/kernels " + cli + " classify -q " + dir +
                          "/ph/excretory.nii.gz --classes 3 -o " + dir + "/out 2> " + dir +
                          "/err.txt";
  EXPECT_NE(std::system(cmd.c_str()), 0);
  std::ifstream in(dir + "/err.txt");
  const std::string err((std::istreambuf_iterator<char>(in)), {});
  EXPECT_NE(err.find("voxfuse: error: "), std::string::npos) << err;
  EXPECT_NE(err.find("em_estep.cl"), std::string::npos) << err;
  // The compiler's own diagnostic for "= ;", after the log marker.
  const size_t log = err.find("--- build log ---");
  EXPECT_NE(log, std::string::npos) << err;
  EXPECT_NE(err.find("expected expression", log), std::string::npos) << "no build log in: " << err;
  EXPECT_EQ(test::leftover_temporaries(dir + "/out"), std::vector<std::string>{});
}
