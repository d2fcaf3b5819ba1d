#!/usr/bin/env bash
# The whole stopgo test suite: the README's test command, and what .ci/run calls.
# Installs what it needs and is missing (Debian packages, the embedded Rust
# target, a Python venv with fmpy, cargo-fuzz), quickly when it is already there.
# In CI (CI=true) a component that cannot be had or will not start is a
# failure; elsewhere the script says loudly what it skipped.
set -euo pipefail
cd "$(dirname "$0")/.."
root=$PWD
step() { printf '\n==== %s\n' "$*"; }
in_ci() { [ "${CI:-}" = true ]; }
# apt waits up to 10 minutes for another process's package lock instead of failing.
apt_get() { DEBIAN_FRONTEND=noninteractive apt-get -o DPkg::Lock::Timeout=600 "$@"; }

# Incremental compilation caches are a large share of a debug build's disk use
# and buy nothing in a suite that builds each crate once.
export CARGO_INCREMENTAL=0
target=${CARGO_TARGET_DIR:-$root/target}
# Disk: the suite's build directories (debug, release, fuzz, cross targets, the
# Wine prefix, the venv) peaked at 4.0 GiB in a fresh clone with CI=true
# (measured 2026-12-16; it was 6.6 GiB with full debug info). Refuse to start
# with less, saying so, rather than fail half an hour in with "No space left".
disk_need_gib=4
free_gib() { df -Pk "$1" | awk 'NR==2 { printf "%d", $4 / 1048576 }'; }
mkdir -p "$target"
step "disk: $(free_gib "$target") GiB free for $target, $(free_gib "${TMPDIR:-/tmp}") GiB for ${TMPDIR:-/tmp}"
if [ "$(free_gib "$target")" -lt "$disk_need_gib" ]; then
  echo "only $(free_gib "$target") GiB free under $target; the suite needs about $disk_need_gib GiB" >&2
  exit 1
fi

step "system packages"
need_pkgs=()
# bindgen (fmi-sys) needs libclang; the plots need a font.
dpkg -s libclang-dev >/dev/null 2>&1 || need_pkgs+=(libclang-dev)
dpkg -s python3-venv >/dev/null 2>&1 || python3 -c 'import venv, ensurepip' 2>/dev/null || need_pkgs+=(python3-venv)
if [ ${#need_pkgs[@]} -gt 0 ]; then
  echo "installing: ${need_pkgs[*]}"
  apt_get update -qq
  apt_get install -y -qq "${need_pkgs[@]}" >/dev/null
fi

step "embedded target"
embedded=thumbv7em-none-eabihf
if ! rustup target list --installed 2>/dev/null | grep -qx "$embedded"; then
  if ! rustup target add "$embedded" && in_ci; then
    echo "CI: the $embedded target cannot be installed; the embedded build is required" >&2
    exit 1
  fi
fi

step "python venv with fmpy"
venv=$root/.venv
if [ ! -x "$venv/bin/python" ]; then
  python3 -m venv "$venv"
fi
if ! "$venv/bin/python" -c 'import fmpy, pytest, numpy, fmu_manipulation_toolbox' 2>/dev/null; then
  "$venv/bin/pip" install -q --disable-pip-version-check -r tests/python/requirements.txt
fi

step "format and lints"
cargo fmt --all -- --check
cargo clippy --workspace --all-targets -- -D warnings
RUSTDOCFLAGS="-D warnings" cargo doc --workspace --no-deps -q

step "bit-exactness guards"
# Fused multiply-add and platform float math would make the same seed give
# different bits on different machines (clippy.toml forbids mul_add calls too).
if grep -rnE 'mul_add|fast.?math|\.(exp|ln|log|sqrt|powf|sin|cos)\(' kernel/src | grep -v '^[^:]*:[0-9]*:\s*//'; then
  echo "kernel uses fused or platform float math (above); use libm" >&2
  exit 1
fi

step "kernel for the embedded target"
if rustup target list --installed 2>/dev/null | grep -qx "$embedded"; then
  cargo build -p stopgo-kernel --target "$embedded" --release
else
  echo "!!!! WARNING: the $embedded target cannot be had here; checking instead that"
  echo "!!!! the kernel's dependency tree enables no std feature."
  if cargo tree -p stopgo-kernel -e features --prefix none | grep -E '"std"|feature "std"'; then
    echo "kernel dependency tree enables std" >&2
    exit 1
  fi
fi

step "tests, debug"
cargo test --workspace
step "tests, release (the same golden files must hold)"
cargo test --workspace --release

step "fuzz smoke (${FUZZ_SECONDS:=30} s per target)"
# cargo-fuzz needs the nightly toolchain. In CI both must be there (or
# installable): the fuzz targets are part of the suite. Elsewhere a missing
# nightly is reported and the smoke skipped.
if ! cargo +nightly --version >/dev/null 2>&1; then
  if in_ci; then
    echo "CI: the nightly toolchain is missing; the fuzz smoke needs it" >&2
    exit 1
  fi
  echo "!!!! SKIPPED: no nightly toolchain (rustup toolchain install nightly), so no fuzz smoke"
else
  if ! cargo fuzz --version >/dev/null 2>&1; then
    cargo install cargo-fuzz --locked -q
  fi
  bash scripts/fuzz.sh "$FUZZ_SECONDS"
  # In CI, where nothing is built twice, the sanitizer build (about 0.8 GiB)
  # is freed for the stages that follow; elsewhere it is kept for quick re-runs.
  if in_ci; then rm -rf fuzz/target; fi
fi

step "FMU build and fmpy tests"
bash scripts/fmu_importers.sh "$venv"
bash fmu/build.sh
step "Slurm: a real single-node cluster" && bash scripts/slurm.sh
bash scripts/cross.sh  # win64 under Wine, aarch64 and s390x under qemu, wasm32 under Node
"$venv/bin/python" -m pytest -q tests/python
