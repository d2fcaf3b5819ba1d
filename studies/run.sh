#!/usr/bin/env bash
# Runs every study of STUDIES.md (docs/model.md §9) and summarises them.
#
#   studies/run.sh                 # build, run all studies, summary in out/studies/summary/
#   studies/run.sh --update        # the same, and replace the committed studies/summary/
#   THREADS=1 studies/run.sh       # worker threads per batch (default 2)
#   SKIP_BUILD=1 studies/run.sh    # use the binary already built
#
# Builds the CLI in release into $CARGO_TARGET_DIR (default target/), runs each
# studies/*.toml sweep with `stopgo mc` into out/studies/<name>/ (a fresh folder every
# time), then studies/summarize.py reads the CSVs, writes the summary tables (*.csv and
# summary.md) and prints the Markdown. Nothing tracked by git changes unless --update is
# given; then `git diff studies/summary` shows what moved. Results do not depend on
# THREADS.
set -euo pipefail

update=""
for arg in "$@"; do
    case "$arg" in
        --update) update=1 ;;
        -h|--help) sed -n '2,14p' "$0"; exit 0 ;;
        *) echo "error: unknown argument $arg (allowed: --update)" >&2; exit 2 ;;
    esac
done

root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cd "$root"
threads="${THREADS:-2}"
target="${CARGO_TARGET_DIR:-target}"
bin="$target/release/stopgo"

if [ -z "${SKIP_BUILD:-}" ]; then
    cargo build --release -p stopgo-host
fi
[ -x "$bin" ] || { echo "error: $bin not found (build it or unset SKIP_BUILD)" >&2; exit 1; }

revision="$(git rev-parse HEAD 2>/dev/null || echo unknown)"
dirty=""
if ! git diff --quiet HEAD -- kernel host Cargo.toml Cargo.lock 2>/dev/null; then
    dirty=" (working tree differs from HEAD under kernel/, host/ or Cargo.*: the binary includes those edits)"
fi
echo "stopgo at $revision$dirty; $threads thread(s)" >&2

# A fresh results folder: stale folders of another layout would be read too.
rm -rf out/studies
mkdir -p out/studies
log="out/studies/timings.tsv"
printf 'study\tarms_x_runs\twall_seconds\n' > "$log"
start_all=$(date +%s.%N)
for file in studies/*.toml; do
    name="$(basename "$file" .toml)"
    out="out/studies/$name"
    rm -rf "$out"
    t0=$(date +%s.%N)
    echo "== $name" >&2
    "$bin" mc "$file" --out "$out" --threads "$threads" > "$out.log"
    t1=$(date +%s.%N)
    tail -n 1 "$out.log" >&2
    printf '%s\t%s\t%s\n' "$name" "$(tail -n 1 "$out.log" | cut -d' ' -f1)" \
        "$(awk "BEGIN { printf \"%.2f\", $t1 - $t0 }")" >> "$log"
done
end_all=$(date +%s.%N)
total="$(awk "BEGIN { printf \"%.1f\", $end_all - $start_all }")"
printf 'TOTAL\t-\t%s\n' "$total" >> "$log"
echo "all studies: $total s wall" >&2

summary="out/studies/summary"
if [ -n "$update" ]; then
    summary="studies/summary"
fi
python3 studies/summarize.py out/studies "$summary" \
    --revision "$revision$dirty" --threads "$threads"
