#!/usr/bin/env bash
# stopgo on other targets, for real (scripts/test.sh calls it; it runs alone too):
#   bash scripts/cross.sh
#
# 1. The FMUs: fmu/build.sh with every cross binary (win64 and linux64 in
#    stopgo.fmu, aarch64 Linux in stopgo-aarch64.fmu, x86_64-linux,
#    aarch64-linux and x86_64-windows in stopgo-fmi3.fmu); each binary is of
#    the right machine, and stopgo.dll imports Windows system DLLs only
#    (objdump -p).
# 2. The FMU harness (fmu/harness) runs the ring and the open road through
#    the FMI 2 calls and through the FMI 3 calls on linux64, on win64 under
#    Wine and on aarch64 Linux under qemu-user, each loading its own
#    platform's binary from the unpacked FMUs; every platform must print the
#    linux64 digests, bit for bit, and the FMI 3 digests must be the FMI 2
#    ones.
# 3. The kernel's tests, golden files included (cargo test -p stopgo-kernel,
#    in release, and the golden tests in debug too), for
#    aarch64-unknown-linux-gnu and s390x-unknown-linux-gnu (big-endian) under
#    qemu-user, and for wasm32-wasip1 under Node's WASI.
#
# Installs what is missing (Debian packages, Rust targets), quickly when all
# is there. In CI (CI=true) anything that cannot be installed or run is a
# failure; elsewhere it is skipped with a warning and the summary says so.
set -euo pipefail
cd "$(dirname "$0")/.."
root=$PWD
target=${CARGO_TARGET_DIR:-$root/target}
work=$target/cross
mkdir -p "$work"
ci=${CI:-false}
step() { printf '\n==== cross: %s\n' "$*"; }
fail() {
  echo "scripts/cross.sh: $*" >&2
  exit 1
}
skipped=()
# A part that cannot run here: a failure in CI, a loud warning elsewhere.
cannot() {
  if [ "$ci" = true ]; then
    fail "$* (CI=true: this is a failure, not a skip)"
  fi
  echo "!!!! WARNING: skipped: $*" >&2
  skipped+=("$*")
}

case "$(uname -s)-$(uname -m)" in
  Linux-x86_64) ;;
  *)
    cannot "cross-target tests need an x86_64 Linux host, not $(uname -s)-$(uname -m)"
    exit 0
    ;;
esac

step "tools"
# command -> Debian package.
need=()
for pair in x86_64-w64-mingw32-gcc:mingw-w64 x86_64-w64-mingw32-objdump:mingw-w64 \
  qemu-aarch64:qemu-user qemu-s390x:qemu-user \
  aarch64-linux-gnu-gcc:gcc-aarch64-linux-gnu s390x-linux-gnu-gcc:gcc-s390x-linux-gnu \
  node:nodejs; do
  command -v "${pair%%:*}" >/dev/null 2>&1 || need+=("${pair#*:}")
done
wine=$(command -v wine64 || true)
[ -n "$wine" ] || { [ -x /usr/lib/wine/wine64 ] && wine=/usr/lib/wine/wine64; } || true
[ -n "$wine" ] || need+=(wine64)
if [ ${#need[@]} -gt 0 ]; then
  mapfile -t need < <(printf '%s\n' "${need[@]}" | sort -u)
  echo "installing: ${need[*]}"
  if apt-get -o DPkg::Lock::Timeout=600 update -qq &&
    DEBIAN_FRONTEND=noninteractive apt-get -o DPkg::Lock::Timeout=600 install -y -qq \
      --no-install-recommends "${need[@]}" >/dev/null; then
    [ -n "$wine" ] || wine=$(command -v wine64 || echo /usr/lib/wine/wine64)
  else
    cannot "could not install ${need[*]}"
  fi
fi
have() { command -v "$1" >/dev/null 2>&1; }

triples=(x86_64-pc-windows-gnu aarch64-unknown-linux-gnu s390x-unknown-linux-gnu wasm32-wasip1)
sysroot=$(rustc --print sysroot)
for triple in "${triples[@]}"; do
  if [ ! -d "$sysroot/lib/rustlib/$triple/lib" ]; then
    rustup target add "$triple" || cannot "could not add the Rust target $triple"
  fi
done
has_target() { [ -d "$sysroot/lib/rustlib/$1/lib" ]; }

step "FMUs: every binary, of the right machine, Windows system DLLs only"
bash fmu/build.sh >/dev/null
# Unpacks an FMU into DIR and checks each listed binary's ELF/PE machine.
unpack() { # FMU DIR BINARY=MACHINE...
  python3 - "$@" <<'PY'
import shutil, struct, sys, zipfile
fmu, out, wanted = sys.argv[1], sys.argv[2], sys.argv[3:]
shutil.rmtree(out, ignore_errors=True)
with zipfile.ZipFile(fmu) as z:
    z.extractall(out)
    names = set(z.namelist())
machines = {"x86_64-elf": (b"\x7fELF", 0x3E), "aarch64-elf": (b"\x7fELF", 0xB7),
            "x86_64-pe": (b"MZ", 0x8664)}
for item in wanted:
    path, machine = item.split("=")
    if path not in names:
        sys.exit(f"{fmu}: no {path} (it has {sorted(names)})")
    data = open(f"{out}/{path}", "rb").read(4096)
    magic, code = machines[machine]
    if data[:len(magic)] != magic:
        sys.exit(f"{fmu}: {path} is not an {machine} binary")
    if magic == b"MZ":
        pe = struct.unpack_from("<I", data, 0x3C)[0]
        found = struct.unpack_from("<H", data, pe + 4)[0]
    else:
        found = struct.unpack_from("<H", data, 18)[0]
    if found != code:
        sys.exit(f"{fmu}: {path} has machine {found:#x}, not {machine} ({code:#x})")
    print(f"{fmu.rsplit('/', 1)[-1]}: {path}: {machine}")
PY
}
win=false
a64=false
if have x86_64-w64-mingw32-gcc && has_target x86_64-pc-windows-gnu; then win=true; fi
if have aarch64-linux-gnu-gcc && has_target aarch64-unknown-linux-gnu; then a64=true; fi
binaries=(binaries/linux64/stopgo.so=x86_64-elf)
$win && binaries+=(binaries/win64/stopgo.dll=x86_64-pe)
unpack "$target/fmu/stopgo.fmu" "$work/fmu-x86_64" "${binaries[@]}"
binaries3=(binaries/x86_64-linux/stopgo.so=x86_64-elf)
$win && binaries3+=(binaries/x86_64-windows/stopgo.dll=x86_64-pe)
$a64 && binaries3+=(binaries/aarch64-linux/stopgo.so=aarch64-elf)
unpack "$target/fmu/stopgo-fmi3.fmu" "$work/fmu3" "${binaries3[@]}"
# One library serves both FMI versions: the FMI 3 archive's binaries are the
# FMI 2 ones (so the DLL check below covers both).
cmp "$work/fmu3/binaries/x86_64-linux/stopgo.so" "$work/fmu-x86_64/binaries/linux64/stopgo.so" ||
  fail "stopgo-fmi3.fmu's x86_64-linux binary is not stopgo.fmu's linux64 one"
if $win; then
  cmp "$work/fmu3/binaries/x86_64-windows/stopgo.dll" "$work/fmu-x86_64/binaries/win64/stopgo.dll" ||
    fail "stopgo-fmi3.fmu's x86_64-windows binary is not stopgo.fmu's win64 one"
fi
if $a64; then
  unpack "$target/fmu/stopgo-aarch64.fmu" "$work/fmu-aarch64" binaries/linux64/stopgo.so=aarch64-elf
  cmp "$work/fmu3/binaries/aarch64-linux/stopgo.so" "$work/fmu-aarch64/binaries/linux64/stopgo.so" ||
    fail "stopgo-fmi3.fmu's aarch64-linux binary is not stopgo-aarch64.fmu's"
else
  cannot "aarch64 Linux FMU: no Rust target or no aarch64-linux-gnu-gcc"
fi
if $win; then
  # Every DLL stopgo.dll imports must be one that every Windows has. The
  # trackers' commonest FMU failure is a DLL that only the build machine
  # has (libgcc_s_seh-1.dll, libwinpthread-1.dll, a compiler's runtime).
  imports=$(x86_64-w64-mingw32-objdump -p "$work/fmu-x86_64/binaries/win64/stopgo.dll" |
    sed -n 's/^[[:space:]]*DLL Name: //p' | tr 'A-Z' 'a-z' | sort -u)
  [ -n "$imports" ] || fail "objdump -p found no imports in stopgo.dll"
  system='^(kernel32|ntdll|msvcrt|ucrtbase|advapi32|bcrypt|bcryptprimitives|userenv|ws2_32|user32|shell32|ole32|oleaut32|secur32|synchronization|api-ms-win-[a-z0-9-]+)\.dll$'
  foreign=$(grep -Ev "$system" <<<"$imports" || true)
  [ -z "$foreign" ] || fail "stopgo.dll imports DLLs that are not Windows system DLLs: $foreign"
  echo "stopgo.dll imports only:" $imports
else
  cannot "win64 FMU: no Rust target x86_64-pc-windows-gnu or no mingw-w64"
fi

# What fmpy (tests/python's venv) reads from the archives: the platforms it
# would offer, and whether it validates them.
if [ -x .venv/bin/python ] && .venv/bin/python -c 'import fmpy' 2>/dev/null; then
  want="['linux64']"
  $win && want="['linux64', 'win64']"
  .venv/bin/python - "$target/fmu" "$want" "$a64" <<'PY'
import sys
import fmpy
from fmpy.validation import validate_fmu
fmus, want, a64 = sys.argv[1], sys.argv[2], sys.argv[3] == "true"
# fmpy names FMI 3's x86_64-linux and x86_64-windows linux64 and win64 (and
# does not list aarch64-linux, which it loads on aarch64 Linux).
checks = [("stopgo.fmu", want), ("stopgo-fmi3.fmu", want)]
checks += [("stopgo-aarch64.fmu", "['linux64']")] if a64 else []
for name, expected in checks:
    found = str(fmpy.supported_platforms(f"{fmus}/{name}"))
    if found != expected:
        sys.exit(f"fmpy sees platforms {found} in {name}, not {expected}")
    # tests/python validates stopgo.fmu in depth; the aarch64 archive is
    # checked here.
    problems = validate_fmu(f"{fmus}/{name}")
    if problems:
        sys.exit(f"fmpy's validate_fmu refuses {name}: {problems}")
    print(f"fmpy: {name}: {found}, valid")
PY
else
  cannot "fmpy's view of the FMUs: no .venv with fmpy (scripts/test.sh makes it)"
fi

step "FMU harness: linux64, win64 under Wine, aarch64 under qemu-user"
harness_targets=()
$win && harness_targets+=(--target x86_64-pc-windows-gnu)
$a64 && harness_targets+=(--target aarch64-unknown-linux-gnu)
cargo build -q -p stopgo-fmu-harness
[ ${#harness_targets[@]} -eq 0 ] || cargo build -q -p stopgo-fmu-harness "${harness_targets[@]}"
# FMI 2 lines, then FMI 3 lines, on each platform.
{ "$target/debug/stopgo-fmu-harness" "$work/fmu-x86_64" &&
  "$target/debug/stopgo-fmu-harness" "$work/fmu3"; } >"$work/linux64.txt" ||
  fail "the harness failed on linux64"
cat "$work/linux64.txt"
[ "$(grep -c '^fmi2 ' "$work/linux64.txt")" -eq 2 ] || fail "linux64: expected two FMI 2 scenario lines"
[ "$(grep -c '^fmi3 ' "$work/linux64.txt")" -eq 2 ] || fail "linux64: expected two FMI 3 scenario lines"
diff -u <(sed -n 's/^fmi2 //p' "$work/linux64.txt") <(sed -n 's/^fmi3 //p' "$work/linux64.txt") ||
  fail "FMI 3 gives other digests than FMI 2 on linux64 (above)"
echo "linux64: FMI 3 identical to FMI 2"
same() { # NAME OUTPUT
  if ! diff -u "$work/linux64.txt" "$2"; then
    fail "$1 gives other digests than linux64 (above)"
  fi
  echo "$1: identical to linux64"
}

if $win && [ -n "$wine" ] && [ -x "$wine" ]; then
  # A prefix of our own under target/, so that the user's ~/.wine is never
  # touched, and kept, because the first start of Wine takes a while.
  export WINEPREFIX=$work/wine WINEDEBUG=-all WINEDLLOVERRIDES=winemenubuilder.exe=d
  if [ ! -f "$WINEPREFIX/system.reg" ]; then
    timeout 600 "$wine" wineboot --init >/dev/null 2>&1 || true
  fi
  system32=$WINEPREFIX/drive_c/windows/system32
  [ -d "$system32" ] || fail "Wine did not create its prefix $WINEPREFIX"
  if [ ! -f "$system32/bcryptprimitives.dll" ]; then
    # Wine 8.0 (Debian 12) has no bcryptprimitives.dll, whose ProcessPrng
    # Rust's standard library needs on Windows 10 and later.
    x86_64-w64-mingw32-gcc -O2 -shared -s -o "$system32/bcryptprimitives.dll" \
      scripts/wine/bcryptprimitives.c -lbcrypt
  fi
  winpath="Z:$(tr / '\\' <<<"$work/fmu-x86_64")"
  winpath3="Z:$(tr / '\\' <<<"$work/fmu3")"
  { timeout 600 "$wine" "$target/x86_64-pc-windows-gnu/debug/stopgo-fmu-harness.exe" "$winpath" &&
    timeout 600 "$wine" "$target/x86_64-pc-windows-gnu/debug/stopgo-fmu-harness.exe" "$winpath3"; } \
    >"$work/win64.txt" || fail "the harness failed on win64 under Wine (exit $?)"
  same win64 "$work/win64.txt"
else
  cannot "win64 harness: no Wine or no Windows build"
fi

if $a64 && have qemu-aarch64; then
  { timeout 600 qemu-aarch64 -L /usr/aarch64-linux-gnu \
    "$target/aarch64-unknown-linux-gnu/debug/stopgo-fmu-harness" "$work/fmu-aarch64" &&
    timeout 600 qemu-aarch64 -L /usr/aarch64-linux-gnu \
      "$target/aarch64-unknown-linux-gnu/debug/stopgo-fmu-harness" "$work/fmu3"; } \
    >"$work/aarch64.txt" || fail "the harness failed on aarch64 under qemu-user"
  same aarch64 "$work/aarch64.txt"
else
  cannot "aarch64 harness: no qemu-aarch64 or no aarch64 build"
fi

step "kernel tests on aarch64 and s390x (qemu-user) and wasm32-wasip1 (Node's WASI)"
export CARGO_TARGET_AARCH64_UNKNOWN_LINUX_GNU_RUNNER="qemu-aarch64 -L /usr/aarch64-linux-gnu"
export CARGO_TARGET_S390X_UNKNOWN_LINUX_GNU_RUNNER="qemu-s390x -L /usr/s390x-linux-gnu"
export CARGO_TARGET_WASM32_WASIP1_RUNNER="node --experimental-wasi-unstable-preview1 --no-warnings $root/scripts/wasi-run.mjs"
kernel_test() { # TRIPLE NEEDS...
  local triple=$1
  shift
  for tool in "$@"; do
    have "$tool" || { cannot "kernel tests for $triple: no $tool"; return 0; }
  done
  has_target "$triple" || { cannot "kernel tests for $triple: no Rust target"; return 0; }
  # All of them in release (the build that ships, and ten times quicker
  # under qemu than debug), and the golden files in debug too, as natively.
  local profile log
  for profile in release debug; do
    log=$work/kernel-$triple-$profile.log
    local args=(-p stopgo-kernel --target "$triple")
    if [ "$profile" = release ]; then args+=(--release); else args+=(--test golden); fi
    if ! cargo test "${args[@]}" >"$log" 2>&1; then
      tail -n 60 "$log" >&2
      fail "kernel tests ($profile) fail on $triple (whole log: $log)"
    fi
    grep -E '^test result: ' "$log" | sed "s/^/$triple $profile: /"
    # A runner that starts nothing must not pass as "0 passed".
    grep -qE '^test result: ok\. [1-9]' "$log" || fail "no kernel test ran on $triple ($log)"
  done
}
kernel_test aarch64-unknown-linux-gnu qemu-aarch64 aarch64-linux-gnu-gcc
kernel_test s390x-unknown-linux-gnu qemu-s390x s390x-linux-gnu-gcc
kernel_test wasm32-wasip1 node

if [ ${#skipped[@]} -gt 0 ]; then
  printf '\n!!!! cross: %d part(s) skipped:\n' "${#skipped[@]}" >&2
  printf '!!!!   %s\n' "${skipped[@]}" >&2
else
  printf '\ncross: all targets ran and agree\n'
fi
