#!/usr/bin/env bash
# Builds the libFuzzer targets of tests/fuzz in build-fuzz (clang, ASan + UBSan) and runs each
# for a bounded time. usage: scripts/fuzz.sh [--seconds N] [TARGET...]   (default 25 s each)
# Corpus per target: build-fuzz/corpus/<target> (grows between runs), read together with the
# committed seeds (tests/fuzz/seeds/<target>), the dictionary tests/fuzz/<target>.dict if any
# and, for the NIfTI reader, seeds made from the headers in ../shared/data when that folder
# exists (written under build-fuzz; the data folder is only read). A crash, hang (-timeout), leak or allocation over -malloc_limit_mb fails the
# script and leaves the input in build-fuzz/crashes/.
set -euo pipefail
cd "$(dirname "$0")/.."
seconds=25
targets=()
while (($#)); do
  case "$1" in
    --seconds) seconds="$2"; shift 2 ;;
    -h|--help) sed -n 2,8p "$0"; exit 0 ;;
    *) targets+=("$1"); shift ;;
  esac
done
build=build-fuzz
cxx=${VOXFUSE_FUZZ_CXX:-$(command -v clang++-14 || command -v clang++)}
if ((${#targets[@]} == 0)); then
  mapfile -t targets < <(sed -n 's/^voxfuse_fuzz_target(\([a-z0-9_]*\))/\1/p' tests/fuzz/CMakeLists.txt)
fi
launcher=()
if command -v ccache >/dev/null; then launcher=(-DCMAKE_CXX_COMPILER_LAUNCHER=ccache); fi
cmake -S . -B "$build" -DCMAKE_BUILD_TYPE=RelWithDebInfo -DCMAKE_CXX_COMPILER="$cxx" \
  -DVOXFUSE_FUZZ=ON -DVOXFUSE_BUILD_TESTS=OFF -DVOXFUSE_BUILD_BENCH=OFF "${launcher[@]}" >/dev/null
cmake --build "$build" -j2 --target "${targets[@]}"

data=${VOXFUSE_DATA_DIR:-../shared/data}
if [[ -d "$data" ]]; then
  python3 scripts/fuzz_seeds.py "$data" "$build/seeds/fuzz_nifti_header"
fi
mkdir -p "$build/crashes" "$build/tmp"
export TMPDIR="$PWD/$build/tmp"  # the targets' scratch files stay in the build folder
export ASAN_OPTIONS=${ASAN_OPTIONS:-detect_leaks=1:allocator_may_return_null=1}
export UBSAN_OPTIONS=${UBSAN_OPTIONS:-halt_on_error=1:print_stacktrace=1}
status=0
for t in "${targets[@]}"; do
  corpus="$build/corpus/$t"
  mkdir -p "$corpus"
  dirs=("$corpus" "tests/fuzz/seeds/$t")
  [[ -d "$build/seeds/$t" ]] && dirs+=("$build/seeds/$t")
  dict=()
  [[ -f "tests/fuzz/$t.dict" ]] && dict=(-dict="tests/fuzz/$t.dict")
  echo "fuzz: $t for ${seconds}s"
  # A fixed seed (VOXFUSE_FUZZ_SEED, default 1) makes a CI run reproducible: a failure reruns.
  if ! "$build/fuzz/$t" -max_total_time="$seconds" -seed="${VOXFUSE_FUZZ_SEED:-1}" -timeout=10 -rss_limit_mb=2048 \
      -malloc_limit_mb=512 -max_len=4096 -print_final_stats=1 \
      -artifact_prefix="$build/crashes/$t-" "${dict[@]}" "${dirs[@]}" 2>"$build/$t.log"; then
    echo "fuzz: $t FAILED (log $build/$t.log):"; tail -40 "$build/$t.log"; status=1
  else
    grep -E "^stat::(number_of_executed_units|new_units_added)|Done " "$build/$t.log" | tr '\n' ' '; echo
  fi
done
exit $status
