#!/usr/bin/env bash
# Builds a wheel of the Python package voxfuse (pyproject.toml, scikit-build-core) into
# DIR (default dist/) for the interpreter PYTHON (default /usr/bin/python3, whose NumPy and
# nibabel Debian ships). Needs scripts/install-deps.sh's packages and PyPI for
# scikit-build-core. The CMake build stays in $VOXFUSE_WHEEL_BUILD (default build-wheel/) for
# the next run; ccache is used when installed. usage: scripts/build-wheel.sh [DIR]
set -euo pipefail
cd "$(dirname "$0")/.."
out=${1:-dist}
python=${PYTHON:-/usr/bin/python3}
args=(--config-settings="build-dir=${VOXFUSE_WHEEL_BUILD:-build-wheel}")
if command -v ccache >/dev/null; then
  args+=(--config-settings=cmake.define.CMAKE_CXX_COMPILER_LAUNCHER=ccache)
fi
if ! "$python" -m pip --version >/dev/null 2>&1; then
  # Debian's interpreter has no pip of its own: build from a throw-away venv.
  venv=$(mktemp -d)
  trap 'rm -rf "$venv"' EXIT
  "$python" -m venv --system-site-packages "$venv"
  python="$venv/bin/python"
fi
"$python" -m pip wheel --no-deps -w "$out" "${args[@]}" .
ls -1 "$out"/voxfuse-*.whl
