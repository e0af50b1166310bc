#!/usr/bin/env bash
# firesim's convergence study on a GPU (docs/convergence.md): python -m sim.bench.convergence on the
# shipped match and paper scenes, in time (fixed substeps per frame, halved three times) and in space
# (fluid resolutions at a fixed dt), and the burner's flame height at finer grids (flame5, flame10,
# not in the default steps). Run from the repository root with Warp importable; outputs
# under $OUT (default out/convergence). `DEV=cpu SECONDS_DT=0.1 SECONDS_DX=0.1 bash
# scripts/gpu_convergence.sh` is a dry run on any machine.
set -uo pipefail
OUT="${OUT:-out/convergence}"
mkdir -p "$OUT"
if [ -n "${PYTHON:-}" ]; then PY="$PYTHON"; elif [ -x .venv/bin/python ]; then PY=.venv/bin/python; else PY=python3; fi
DEV="${DEV:-cuda}"
SDT="${SECONDS_DT:-6}"
SDX="${SECONDS_DX:-3}"
[ $# -gt 0 ] || set -- match_dt paper_dt match_dx paper_dx
conv() {  # conv NAME SCENE SECONDS [arguments]
    local name="$1" scene="$2" secs="$3"; shift 3
    "$PY" -m sim.bench.convergence "scenes/$scene.toml" --device "$DEV" --seconds "$secs" "$@" \
        --json "$OUT/$name.json" > "$OUT/$name.txt" 2>&1
    echo "$name: exit $?"; grep -vE "^(Module|Warp|   )" "$OUT/$name.txt" | tail -8
}
for step in "$@"; do
    case "$step" in
    match_dt) conv match_dt match_bend "$SDT" --set domain.resolution=30 --substeps 16,32,64,128 ;;
    paper_dt) conv paper_dt paper_crumple "$SDT" --substeps 8,16,32,64 ;;
    match_dx) conv match_dx match_bend "$SDX" --substeps 64 --resolutions 24,32,48,64 ;;
    paper_dx) conv paper_dx paper_crumple "$SDX" --substeps 32 --resolutions 24,32,48 ;;
    flame5|flame10)  # the burner's flame height against Heskestad at D*/dx = 5 or 10 (docs/validation.md)
        r="${step#flame}"
        "$PY" -m sim.bench.plume --device "$DEV" --hrr "${FLAME_HRR:-50,200,1000}" --dstar-dx "$r" \
            --time "${FLAME_TIME:-6}" --average "${FLAME_AVERAGE:-4}" --set time.max_substeps=512 \
            --json "$OUT/$step.json" > "$OUT/$step.txt" 2>&1
        echo "$step: exit $?"; grep -vE "^(Module|Warp|   )" "$OUT/$step.txt" | tail -8 ;;
    *) echo "unknown step $step" ;;
    esac
done
