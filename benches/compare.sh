#!/usr/bin/env bash
# Side-by-side throughput of stopgo and a straightforward NumPy implementation of the same model
# (benches/numpy_newell.py) on the same ring workload, on one core, in one run; prints
# vehicle-steps per second for each and the ratio stopgo / NumPy. Target: at least 7.
#
#   bash benches/compare.sh              # from the repository root
#   PYTHON=/path/to/python bash benches/compare.sh
#   ROUNDS=5 RUNS=100 STEPS=2400 bash benches/compare.sh
#   KERNEL=sim bash benches/compare.sh   # the scalar Sim instead of the lock-step kernel
#
# stopgo's side steps the lock-step kernel that `stopgo mc` runs (Lanes<256, 8>, 8 runs at a
# time; KERNEL=lanes, the default) or the scalar Sim (KERNEL=sim), run after run.
#
# Workloads: ring of 200 vehicles on 6 km, 100 runs x 2400 steps (tau = 1.5 s, one hour), all HV
# and 10 % MAV; each side also computes the ring metric (cross-vehicle speed std) every step.
# The two sides are timed alternately, ROUNDS times each, and the best time of each is kept, so
# that load from other processes on a shared machine hits both alike and is filtered out.
# Both are pinned to CPU 0 with taskset where it exists; NumPy is limited to one thread.
set -euo pipefail

cd "$(dirname "$0")/.."
PYTHON="${PYTHON:-.venv/bin/python}"
ROUNDS="${ROUNDS:-3}"
KERNEL="${KERNEL:-lanes}"
RUNS="${RUNS:-100}"
STEPS="${STEPS:-2400}"
VEHICLES=200
LENGTH=6000

if [[ ! -x "$PYTHON" ]] && ! command -v "$PYTHON" >/dev/null 2>&1; then
    echo "compare.sh: no Python at '$PYTHON'; create .venv from tests/python/requirements.txt or set PYTHON" >&2
    exit 2
fi
PIN=()
if command -v taskset >/dev/null 2>&1; then
    PIN=(taskset -c 0)
fi
# One thread for every BLAS/OpenMP pool NumPy might start. OPENBLAS_CORETYPE and
# OPENBLAS_L2_SIZE, where the machine sets them to work around old OpenBLAS bugs, slow a
# current NumPy: they are unset for the NumPy command alone.
NUMPY_ENV=(env -u OPENBLAS_CORETYPE -u OPENBLAS_L2_SIZE
    OMP_NUM_THREADS=1 OPENBLAS_NUM_THREADS=1 MKL_NUM_THREADS=1)

echo "== machine"
echo "cpus: $(nproc); cpu: $(grep -m1 'model name' /proc/cpuinfo | cut -d: -f2- | sed 's/^ *//')"
echo "pinning: ${PIN[*]:-none (no taskset)}"
echo "python: $PYTHON ($("$PYTHON" -c 'import sys, numpy; print(sys.version.split()[0], "numpy", numpy.__version__)'))"
echo "rust: $(rustc --version)"

echo "== build (release)"
cargo build --release --quiet --example throughput
TARGET_DIR="${CARGO_TARGET_DIR:-target}"
STOPGO="$TARGET_DIR/release/examples/throughput"

echo "== NumPy model self-check"
"${NUMPY_ENV[@]}" "${PIN[@]}" "$PYTHON" benches/numpy_newell.py --check-only

# best RATE from lines "NAME vehicle_steps_per_s=R spread_end=S"
rate() { sed -n 's/.*vehicle_steps_per_s=\([^ ]*\).*/\1/p'; }
spread() { sed -n 's/.*spread_end=\([^ ]*\).*/\1/p'; }
max() { awk 'BEGIN { m = 0 } { if ($1 + 0 > m) m = $1 + 0 } END { printf "%.4e", m }'; }

SUMMARY=()
for mav in 0 0.1; do
    common=(--runs "$RUNS" --vehicles "$VEHICLES" --length "$LENGTH" --steps "$STEPS" --mav "$mav")
    kernel=(--kernel "$KERNEL")
    stopgo_rates=() stopgo_all_rates=() numpy_rates=()
    echo "== ring $LENGTH m, $VEHICLES vehicles, MAV share $mav, $RUNS runs x $STEPS steps, $ROUNDS rounds, kernel $KERNEL"
    for round in $(seq "$ROUNDS"); do
        line=$("${PIN[@]}" "$STOPGO" "${common[@]}" "${kernel[@]}" --repeat 1 --no-vehicle-metrics | tail -1)
        stopgo_rates+=("$(rate <<<"$line")"); stopgo_spread=$(spread <<<"$line")
        line=$("${PIN[@]}" "$STOPGO" "${common[@]}" "${kernel[@]}" --repeat 1 | tail -1)
        stopgo_all_rates+=("$(rate <<<"$line")")
        line=$("${NUMPY_ENV[@]}" "${PIN[@]}" "$PYTHON" benches/numpy_newell.py "${common[@]}" --repeat 1 --no-check | tail -1)
        numpy_rates+=("$(rate <<<"$line")"); numpy_spread=$(spread <<<"$line")
        echo "round $round: stopgo ${stopgo_rates[-1]} (with per-vehicle accumulators ${stopgo_all_rates[-1]}), numpy ${numpy_rates[-1]} vehicle-steps/s"
    done
    best_stopgo=$(printf '%s\n' "${stopgo_rates[@]}" | max)
    best_stopgo_all=$(printf '%s\n' "${stopgo_all_rates[@]}" | max)
    best_numpy=$(printf '%s\n' "${numpy_rates[@]}" | max)
    ratio=$(awk -v a="$best_stopgo" -v b="$best_numpy" 'BEGIN { printf "%.2f", a / b }')
    ratio_all=$(awk -v a="$best_stopgo_all" -v b="$best_numpy" 'BEGIN { printf "%.2f", a / b }')
    echo "best: stopgo $best_stopgo, numpy $best_numpy vehicle-steps/s"
    echo "mean cross-vehicle speed std at the end: stopgo $stopgo_spread, numpy $numpy_spread m/s (same model, different noise streams)"
    SUMMARY+=("| ring 6 km, 200 vehicles, MAV $mav | $best_stopgo | $best_stopgo_all | $best_numpy | $ratio | $ratio_all |")
done

echo "== summary (vehicle-steps/s, best of $ROUNDS, one core)"
echo "| workload | stopgo | stopgo + per-vehicle accumulators | NumPy | ratio | ratio (with accumulators) |"
echo "|---|---|---|---|---|---|"
printf '%s\n' "${SUMMARY[@]}"
