#!/usr/bin/env bash
# Runs every fuzz target of fuzz/ (cargo-fuzz, nightly) for SECONDS each and
# prints, per target, the executions and the crashes found.
#
#   bash scripts/fuzz.sh SECONDS [TARGET...]      # default: all targets
#
# Each target starts from its corpus in fuzz/corpus/TARGET (not tracked), the
# hand-made starting inputs in fuzz/seeds/TARGET and the inputs kept in
# fuzz/regressions/TARGET (both tracked). libFuzzer runs in fork mode and
# keeps going after a crash, so the counts cover the whole time; every
# crashing input is saved in fuzz/artifacts/TARGET/. To keep it as a regression
# test, copy it to fuzz/regressions/TARGET/ (tests/fuzz_regressions.rs replays
# every file there in the normal test suite) and fix the bug.
# Exit status: 0 when no target crashed, 1 otherwise, 2 on bad usage.
set -euo pipefail
cd "$(dirname "$0")/.."

seconds=${1:-}
if ! [[ $seconds =~ ^[1-9][0-9]*$ ]]; then
  echo "usage: bash scripts/fuzz.sh SECONDS [TARGET...]   (SECONDS a whole number >= 1)" >&2
  exit 2
fi
shift
if [ $# -gt 0 ]; then
  targets=("$@")
else
  targets=(state_decode config_sim scenario_show fmu_deserialize)
fi

if ! cargo +nightly --version >/dev/null 2>&1; then
  echo "fuzz.sh: the nightly toolchain is missing (rustup toolchain install nightly)" >&2
  exit 1
fi
if ! cargo fuzz --version >/dev/null 2>&1; then
  echo "fuzz.sh: cargo-fuzz is missing (cargo install cargo-fuzz)" >&2
  exit 1
fi

if ! cargo +nightly fuzz build >/dev/null 2>&1; then
  cargo +nightly fuzz build  # again, to show the error
  exit 1
fi
logs=$(mktemp -d)
trap 'rm -rf "$logs"' EXIT
failed=0
results=()
for t in "${targets[@]}"; do
  corpus=fuzz/corpus/$t
  artifacts=fuzz/artifacts/$t
  mkdir -p "$corpus" "$artifacts" "fuzz/seeds/$t" "fuzz/regressions/$t"
  before=$(find "$artifacts" -type f | wc -l)
  status=ok
  # -timeout: an input taking over 10 s is a hang; -rss_limit_mb: 2 GB.
  # One forked worker, restarted after each crash, hang or out-of-memory.
  if ! cargo +nightly fuzz run "$t" "$corpus" "fuzz/seeds/$t" "fuzz/regressions/$t" -- \
      -max_total_time="$seconds" -timeout=10 -rss_limit_mb=2048 \
      -fork=1 -ignore_crashes=1 -ignore_timeouts=1 -ignore_ooms=1 \
      >"$logs/$t.log" 2>&1; then
    status=FAILED
  fi
  after=$(find "$artifacts" -type f | wc -l)
  # The fork-mode parent reports "#EXECS: cov: ... crash: C ..." lines.
  execs=$(sed -n 's/^#\([0-9][0-9]*\): cov:.*/\1/p' "$logs/$t.log" | tail -n 1)
  crashes=$((after - before))
  if [ "$crashes" -gt 0 ]; then
    status=FAILED
  fi
  if [ "$status" != ok ]; then
    failed=1
  fi
  results+=("$(printf '%-16s %14s %8s  %s' "$t" "${execs:-?}" "$crashes" "$status")")
  if [ "$status" != ok ]; then
    echo "---- $t: last lines of the fuzzer's output" >&2
    tail -n 40 "$logs/$t.log" >&2
    find "$artifacts" -type f -newer "$logs" -printf '     new input: %p\n' >&2 || true
  fi
done

printf '\n%-16s %14s %8s  %s\n' target executions crashes status
printf '%s\n' "${results[@]}"
exit "$failed"
