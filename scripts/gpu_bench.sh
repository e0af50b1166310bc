#!/usr/bin/env bash
# firesim's benchmark recipe for a machine with an NVIDIA GPU (docs/performance.md). Run it from the
# repository root after `pip install -e ".[test]"` (Warp, numpy and pytest importable):
#
#   bash scripts/gpu_bench.sh                  # the default steps: bench, peer
#   bash scripts/gpu_bench.sh bench profile    # any steps below, in the order given
#   bash scripts/gpu_bench.sh ab=669e1e9 test  # this tree against an earlier release, then the tests
#
# Steps (outputs under $OUT):
#   bench     `firesim bench`: coupled match and smoke-only plume at $BENCH_RES, stage times, kernel
#             bandwidth, per-kernel profile, the Poisson solve                 -> bench.json, bench.txt
#   peer      Taichi's MGPCG beside ours on the same Poisson problem (needs `pip install
#             taichi==1.7.4`; skipped with a note when taichi is not importable) -> peer.json, peer.txt
#   ab=REV    the git revision REV (extracted with `git archive` into a temporary folder) and then this
#             tree, one after the other on the same device: the only figures that compare
#                                                            -> ab_base.json/.txt, ab_new.json/.txt
#   test      the CUDA variants of the fluid, solid, coupling and graph-capture tests  -> pytest.txt
#   variants  python -m sim.bench.variants: alternative forms of the heaviest kernels
#                                                                            -> variants.json/.txt
#   profile   Nsight Compute (`ncu` on PATH) on the first launches of the heaviest kernels of a
#             direct (uncaptured) coupled substep at $NCU_RES (default 256)              -> ncu.txt
# Every run also writes device.txt (the card, its driver and memory; Python, Warp and numpy).
#
# Environment: PYTHON (default .venv/bin/python when present, else python3), BENCH_DEVICE (cuda),
# BENCH_RES (128,256), BENCH_REPEATS (3), OUT (out/gpu_bench), WARP_CACHE_PATH (default
# ~/.cache/firesim/warp, as `make`). `BENCH_DEVICE=cpu BENCH_RES=16 bash scripts/gpu_bench.sh bench
# test` is a dry run on any machine.
set -uo pipefail

OUT="${OUT:-out/gpu_bench}"
mkdir -p "$OUT" && OUT="$(cd "$OUT" && pwd)"
export WARP_CACHE_PATH="${WARP_CACHE_PATH:-$HOME/.cache/firesim/warp}"
if [ -n "${PYTHON:-}" ]; then PY="$PYTHON"; elif [ -x .venv/bin/python ]; then PY=.venv/bin/python; else PY=python3; fi
case "$PY" in /*) ;; */*) PY="$PWD/$PY" ;; esac   # absolute, so that the ab step can run elsewhere
DEV="${BENCH_DEVICE:-cuda}"
RES="${BENCH_RES:-128,256}"
REPEATS="${BENCH_REPEATS:-3}"
KSEL=cuda; [ "$DEV" = cpu ] && KSEL=cpu
[ $# -gt 0 ] || set -- bench peer

{ command -v nvidia-smi > /dev/null && nvidia-smi --query-gpu=name,driver_version,memory.total --format=csv,noheader
  "$PY" -c "import sys, warp, numpy; print('python', sys.version.split()[0], 'warp', warp.__version__, 'numpy', numpy.__version__)"; } \
    2>&1 | tee "$OUT/device.txt"
"$PY" -c "import warp" 2> /dev/null || { echo "warp is not importable by $PY: pip install -e . first"; exit 2; }

bench() {  # bench NAME [extra firesim bench arguments]: one run, its JSON and its printed tables
    local name="$1"; shift
    "$PY" -m sim.cli bench --device "$DEV" --res "$RES" --repeats "$REPEATS" "$@" \
        --json "$OUT/$name.json" > "$OUT/$name.txt" 2>&1
    echo "$name: exit $?"
}

for step in "$@"; do
    case "$step" in
    bench)
        bench bench --profile
        grep -E "^(match|plume|poisson) " "$OUT/bench.txt" ;;
    peer)
        if "$PY" -c "from taichi.examples.algorithm.mgpcg_advanced import MGPCG" > /dev/null 2>&1; then
            bench peer --scenes none --peer taichi
            tail -n 12 "$OUT/peer.txt"
        else
            echo "peer: taichi is not importable by $PY (pip install taichi==1.7.4); skipped"
        fi ;;
    ab=*)
        rev="${step#ab=}"
        base="$(mktemp -d)"
        git archive "$rev" | tar -x -C "$base" || { echo "ab: no revision $rev"; rm -rf "$base"; exit 2; }
        (cd "$base" && PYTHONPATH="$base" "$PY" -m sim.cli bench --device "$DEV" --res "$RES" \
            --repeats "$REPEATS" --profile --json "$OUT/ab_base.json" > "$OUT/ab_base.txt" 2>&1)
        echo "ab_base ($rev): exit $?"
        rm -rf "$base"
        bench ab_new --profile
        grep -hE "^(match|plume|poisson) " "$OUT/ab_base.txt" "$OUT/ab_new.txt" ;;
    test)
        "$PY" -m pytest -q -p no:cacheprovider -k "$KSEL" tests/fluid tests/solid tests/coupling \
            tests/sim/test_capture.py > "$OUT/pytest.txt" 2>&1
        echo "test: exit $?"; tail -n 3 "$OUT/pytest.txt" ;;
    variants)
        "$PY" -m sim.bench.variants --device "$DEV" --res "$RES" --parts "${PARTS:-cells,face,poisson}" \
            --json "$OUT/variants.json" > "$OUT/variants.txt" 2>&1
        echo "variants: exit $?"; grep -v "^Warp" "$OUT/variants.txt" | tail -n 40 ;;
    profile)
        command -v ncu > /dev/null || { echo "profile: ncu (Nsight Compute) is not on PATH"; continue; }
        kernels="${NCU_KERNELS:-advect_cells_traced|advect_cells_mc2|advect_face_traced|apply_face_force|first_red|smooth_first|smooth_colour|residual|restrict_residual|prolong_add|matvec_dot|update_solution|pressure_correct_face|solid_geometry}"
        ncu --target-processes all --kernel-name "regex:$kernels" --launch-count "${NCU_COUNT:-70}" \
            --section SpeedOfLight --section MemoryWorkloadAnalysis --section Occupancy --section LaunchStats \
            "$PY" -m sim.cli bench --device "$DEV" --res "${NCU_RES:-256}" --scenes match --repeats 1 \
            --warmup 0 --capture off --no-poisson > "$OUT/ncu.txt" 2>&1
        echo "profile: exit $?"
        grep -E "^  [a-z_]+.*\(|Duration|DRAM Throughput|Compute \(SM\) Throughput|Achieved Occupancy|Registers Per Thread" \
            "$OUT/ncu.txt" | head -n 150 ;;
    *)
        echo "unknown step $step (bench, peer, ab=REV, test, variants, profile)"; exit 2 ;;
    esac
done
