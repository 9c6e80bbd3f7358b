#!/usr/bin/env bash
# AddressSanitizer + UndefinedBehaviorSanitizer run of the whole test suite: configures
# build-asan with -DVOXFUSE_SANITIZE=ON (benchmarks off; every test program and the CLI the
# tests drive are built), builds it and runs CTest under it. Any ASan report, leak or UB
# report fails the run (halt_on_error). Suppressions, each with its reason, live in
# scripts/sanitize/*.supp. usage: scripts/check-sanitize.sh [extra ctest arguments]
set -euo pipefail
cd "$(dirname "$0")/.."
build=${VOXFUSE_ASAN_BUILD:-build-asan}
launcher=()
if command -v ccache >/dev/null; then launcher=(-DCMAKE_CXX_COMPILER_LAUNCHER=ccache); fi
# -O1 -g1: quicker to build than -O2 -g, still with line numbers in every report.
cmake -S . -B "$build" -DCMAKE_BUILD_TYPE=RelWithDebInfo \
  -DCMAKE_CXX_FLAGS_RELWITHDEBINFO="-O1 -g1 -DNDEBUG" -DVOXFUSE_SANITIZE=ON \
  -DVOXFUSE_BUILD_BENCH=OFF "${launcher[@]}" >/dev/null
cmake --build "$build" -j2
supp="$PWD/scripts/sanitize"
export ASAN_OPTIONS="detect_leaks=1:halt_on_error=1:abort_on_error=0:detect_stack_use_after_return=0"
export UBSAN_OPTIONS="halt_on_error=1:print_stacktrace=1:suppressions=$supp/ubsan.supp"
export LSAN_OPTIONS="suppressions=$supp/lsan.supp:print_suppressions=0"
ctest --test-dir "$build" -j2 --output-on-failure "$@"
