#!/usr/bin/env bash
# The benchmark suite: runs the bench programs of an existing build, writes
# bench/results/<part>.json and draws docs/charts/<part>.png (matplotlib, Debian's
# /usr/bin/python3). Parts: classify (speed/accuracy front + scikit-learn), render (ray-casting
# front + VTK), stability (noise, bias, phantom contrast), roofline (this machine's limits and
# every kernel's achieved GB/s and GFLOP/s; reads render.json for the ray caster's point).
#
# usage: bench/run_suite.sh [--only classify|render|stability|roofline|charts] [--quick]
#                           [--build DIR]
#   --quick   fewer cases and repetitions (about 3 minutes instead of about 15)
#   --build   the build folder holding bin/bench_* (default build/)
#   --only charts redraws the PNGs from the JSON already in bench/results.
set -euo pipefail

ROOT=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
BUILD=$ROOT/build
ONLY=all
QUICK=""
while [ $# -gt 0 ]; do
  case "$1" in
    --only) ONLY=${2:?--only needs a part}; shift 2 ;;
    --quick) QUICK=--quick; shift ;;
    --build)
      [ -d "${2:?--build needs a folder}" ] || { echo "run_suite.sh: --build $2 is not a folder" >&2; exit 2; }
      BUILD=$(cd "$2" && pwd); shift 2 ;;
    -h|--help) sed -n '2,12p' "$0" | sed 's/^# \{0,1\}//'; exit 0 ;;
    *) echo "run_suite.sh: unknown argument '$1' (see --help)" >&2; exit 2 ;;
  esac
done
case "$ONLY" in all|classify|render|stability|roofline|charts) ;;
  *) echo "run_suite.sh: --only '$ONLY' is not classify, render, stability, roofline or charts" >&2
     exit 2 ;;
esac

PY=/usr/bin/python3
BIN=$BUILD/bin
RES=$ROOT/bench/results
CHARTS=$ROOT/docs/charts
TMP=$(mktemp -d /tmp/voxfuse-suite.XXXXXX)
trap 'rm -rf "$TMP"' EXIT
mkdir -p "$RES" "$CHARTS"

need() {
  [ -x "$BIN/$1" ] || { echo "run_suite.sh: $BIN/$1 not found (build first, or --build DIR)" >&2; exit 1; }
}
[ -x "$PY" ] || { echo "run_suite.sh: $PY not found (apt-get install python3-matplotlib)" >&2; exit 1; }
want() { [ "$ONLY" = all ] || [ "$ONLY" = "$1" ]; }
log() { echo "run_suite.sh: $(date +%H:%M:%S) $*" >&2; }

# Wraps a part's JSON files into bench/results/<part>.json with the run's conditions
# (date, commit, quick, load average before and after, seconds), atomically.
# usage: finish PART T0 LOAD0 key=file...
finish() {
  local part=$1 t0=$2 load0=$3
  shift 3
  "$PY" - "$RES/$part.json" "$part" "$t0" "$load0" "$QUICK" "$(git -C "$ROOT" rev-parse --short HEAD 2>/dev/null || echo unknown)" "$@" <<'PYEOF'
import json, os, sys, time
out, part, t0, load0, quick, commit = sys.argv[1:7]
doc = {"part": part, "suite": {
    "date_utc": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()), "commit": commit,
    "quick": quick == "--quick", "seconds": round(time.time() - float(t0), 1),
    "load_average_before": float(load0), "load_average_after": os.getloadavg()[0],
    "cpus": os.cpu_count()}}
for kv in sys.argv[7:]:
    key, path = kv.split("=", 1)
    with open(path) as f:
        text = f.read()
    try:
        doc[key] = json.loads(text)
    except ValueError as e:
        raise SystemExit("run_suite.sh: %s (for %s) is not JSON: %s" % (path, key, e))
tmp = out + ".tmp"
with open(tmp, "w") as f:
    json.dump(doc, f, indent=1)
    f.write("\n")
os.replace(tmp, out)
PYEOF
  log "wrote $RES/$part.json"
}
load() { cut -d' ' -f1 /proc/loadavg; }

if want classify; then
  need bench_classify
  log "classify: speed/accuracy front on SRI24, scikit-learn in the same run"
  t0=$(date +%s); l0=$(load)
  "$BIN/bench_classify" front $QUICK --reps 2 > "$TMP/classify.json"
  finish classify "$t0" "$l0" bench="$TMP/classify.json"
fi

if want render; then
  need bench_render
  log "render: ray-casting front (reference step 0.05 voxel), VTK in the same run"
  t0=$(date +%s); l0=$(load)
  RREPS=3; [ -n "$QUICK" ] && RREPS=2
  "$BIN/bench_render" --front $QUICK --reps $RREPS --save-dir "$TMP" > "$TMP/render.json"
  # Cross-check of the C++ RMSE / SSIM against numpy on the PNGs the bench wrote.
  read -r RMSE SSIM < <("$PY" -c '
import json, sys
for c in json.load(open(sys.argv[1]))["front"]:
    if c["scene"] == "sri24-t1" and c["kind"] == "step" and c["step_vox"] == 2:
        print(c["rmse"], c["ssim"])' "$TMP/render.json")
  "$PY" "$ROOT/bench/peers/image_metrics.py" check "$TMP/sri24-t1-step2.png" \
    "$TMP/sri24-t1-reference.png" "$RMSE" "$SSIM" >&2
  parts=(bench="$TMP/render.json")
  if command -v xvfb-run > /dev/null; then
    VREPS=3; [ -n "$QUICK" ] && VREPS=2
    VSTEPS=0.25,0.5,1,2; [ -n "$QUICK" ] && VSTEPS=0.5,2
    xvfb-run -a "$PY" "$ROOT/bench/peers/vtk_raycast.py" --front --reps $VREPS \
      --front-steps $VSTEPS > "$TMP/vtk.json"
    parts+=(vtk="$TMP/vtk.json")
  else
    log "render: xvfb-run missing, no VTK point (apt-get install xvfb)"
  fi
  finish render "$t0" "$l0" "${parts[@]}"
fi

if want stability; then
  need bench_classify
  log "stability: noise, bias (SRI24) and contrast (phantom)"
  t0=$(date +%s); l0=$(load)
  "$BIN/bench_classify" stability $QUICK > "$TMP/stability.json"
  finish stability "$t0" "$l0" bench="$TMP/stability.json"
fi

if want roofline; then
  need bench_roofline
  need bench_classify
  need bench_slices
  need bench_surfaces
  log "roofline: triad and FMA limits, EM kernels' achieved rates"
  t0=$(date +%s); l0=$(load)
  "$BIN/bench_roofline" $QUICK > "$TMP/roofline.json"
  "$BIN/bench_classify" speed-sri24 > "$TMP/em.json"
  "$BIN/bench_slices" > "$TMP/slices.json"
  "$BIN/bench_surfaces" --reps 3 --ref-reps 1 > "$TMP/surfaces.json"
  finish roofline "$t0" "$l0" limits="$TMP/roofline.json" em="$TMP/em.json" \
    slices="$TMP/slices.json" surfaces="$TMP/surfaces.json"
fi

# Charts: every part whose JSON is present (one clear line for a missing one).
for part in classify render stability roofline; do
  if want "$part" || [ "$ONLY" = charts ]; then
    "$PY" "$ROOT/bench/charts/$part.py" "$RES" "$CHARTS/$part.png"
    log "drew $CHARTS/$part.png"
  fi
done
