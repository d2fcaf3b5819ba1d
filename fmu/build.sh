#!/usr/bin/env bash
# Builds the FMI 2.0 and FMI 3.0 co-simulation FMUs with every binary this
# machine can build, and prints their paths (target/fmu/stopgo.fmu last):
#   bash fmu/build.sh
#
#   FMU                           folder in binaries/          built from
#   target/fmu/stopgo.fmu         linux64/stopgo.so            x86_64-unknown-linux-gnu
#                                 win64/stopgo.dll             x86_64-pc-windows-gnu (mingw-w64)
#                                 darwin64/stopgo.dylib        x86_64- and aarch64-apple-darwin (on a Mac)
#   target/fmu/stopgo-aarch64.fmu linux64/stopgo.so            aarch64-unknown-linux-gnu
#   target/fmu/stopgo-fmi3.fmu    x86_64-linux/stopgo.so       x86_64-unknown-linux-gnu
#                                 aarch64-linux/stopgo.so      aarch64-unknown-linux-gnu
#                                 x86_64-windows/stopgo.dll    x86_64-pc-windows-gnu (mingw-w64)
#                                 x86_64-darwin/stopgo.dylib   x86_64-apple-darwin (on a Mac)
#                                 aarch64-darwin/stopgo.dylib  aarch64-apple-darwin (on a Mac)
#
# One library serves both FMI versions: it exports the fmi2* and the fmi3*
# functions (their names differ), so each binary above is the same file in
# the FMI 2 FMU and in the FMI 3 one; only modelDescription.xml differs.
# FMI 3 names a folder per architecture, so its one FMU holds every
# platform.
#
# fmpy, like other FMI 2 importers, looks for the binary of aarch64 Linux in
# binaries/linux64, the folder of x86_64 Linux, so the two cannot share one
# FMU: aarch64 Linux gets its own. On macOS, darwin64 holds one universal
# .dylib of both architectures when both Rust targets are installed, else the
# Mac's own (fmpy loads darwin64 on Apple silicon too).
#
# The native binary is always built; a cross binary is built when its Rust
# target (rustup target add TRIPLE) and its linker (.cargo/config.toml: Debian's
# mingw-w64 and gcc-aarch64-linux-gnu) are there, and skipped with a note on
# stderr otherwise; scripts/cross.sh installs them and checks that nothing was
# skipped. modelDescription.xml and documentation/index.html are written from
# the variable table by the stopgo-fmu-description binary, so they always
# match the library. Needs cargo and python3 (its zipfile module); quick when
# nothing changed. $CARGO_TARGET_DIR moves target/.
set -euo pipefail
cd "$(dirname "$0")/.."
target=${CARGO_TARGET_DIR:-$PWD/target}
note() { echo "fmu/build.sh: $*" >&2; }

python=python3
command -v "$python" >/dev/null 2>&1 || python=python

# The machine: which FMU and folder its own build goes to.
os=$(uname -s)
arch=$(uname -m)
# native3 is its FMI 3 folder.
case "$os-$arch" in
  Linux-x86_64) native=(stopgo linux64 so) native3=x86_64-linux ;;
  Linux-aarch64 | Linux-arm64) native=(stopgo-aarch64 linux64 so) native3=aarch64-linux ;;
  Darwin-x86_64) native=(stopgo darwin64 dylib) native3=x86_64-darwin ;;
  Darwin-arm64) native=(stopgo darwin64 dylib) native3=aarch64-darwin ;;
  MINGW*-x86_64 | MSYS*-x86_64 | CYGWIN*-x86_64) native=(stopgo win64 dll) native3=x86_64-windows ;;
  *)
    note "no FMI 2 platform folder for $os-$arch (FMI 2 defines linux64, win64 and darwin64)"
    exit 1
    ;;
esac

# The cdylib's file name for a target OS.
library_name() {
  case "$1" in
    windows) echo stopgo_fmu.dll ;;
    darwin) echo libstopgo_fmu.dylib ;;
    *) echo libstopgo_fmu.so ;;
  esac
}

sysroot=$(rustc --print sysroot)
has_rust_target() { [ -d "$sysroot/lib/rustlib/$1/lib" ]; }

# Stages a binary into its FMU's folder. (No associative arrays: macOS's
# bash is 3.2.)
rm -rf "$target/fmu/stage"
staged=" "
stage_binary() { # FMU FOLDER EXT FILE
  local dir=$target/fmu/stage/$1
  mkdir -p "$dir/binaries/$2"
  cp "$4" "$dir/binaries/$2/stopgo.$3"
  case "$staged" in *" $1 "*) ;; *) staged="$staged$1 " ;; esac
}

# .cargo/config.toml names Debian's cross linkers; a native build on a Linux
# without that name (Fedora on aarch64, say) uses the system's cc instead.
if [ "$os-$arch" = Linux-aarch64 ] && ! command -v aarch64-linux-gnu-gcc >/dev/null 2>&1; then
  export CARGO_TARGET_AARCH64_UNKNOWN_LINUX_GNU_LINKER=${CARGO_TARGET_AARCH64_UNKNOWN_LINUX_GNU_LINKER:-cc}
fi

cargo build --release -q -p stopgo-fmu
case "${native[2]}" in
  dll) native_os=windows ;;
  dylib) native_os=darwin ;;
  *) native_os=linux ;;
esac
stage_binary "${native[@]}" "$target/release/$(library_name $native_os)"
stage_binary stopgo-fmi3 "$native3" "${native[2]}" "$target/release/$(library_name $native_os)"

cross_build() { # TRIPLE LINKER FMU FOLDER EXT OS FMI3_FOLDER
  local triple=$1 linker=$2
  if ! has_rust_target "$triple"; then
    note "skipping $4 of $3.fmu: no Rust target $triple (rustup target add $triple)"
    return 0
  fi
  if [ -n "$linker" ] && ! command -v "$linker" >/dev/null 2>&1; then
    note "skipping $4 of $3.fmu: no linker $linker for $triple"
    return 0
  fi
  cargo build --release -q -p stopgo-fmu --lib --target "$triple"
  stage_binary "$3" "$4" "$5" "$target/$triple/release/$(library_name "$6")"
  stage_binary stopgo-fmi3 "$7" "$5" "$target/$triple/release/$(library_name "$6")"
}

case "$os" in
  Linux)
    if [ "$arch" = x86_64 ]; then
      cross_build aarch64-unknown-linux-gnu aarch64-linux-gnu-gcc stopgo-aarch64 linux64 so linux aarch64-linux
    else
      export CARGO_TARGET_X86_64_UNKNOWN_LINUX_GNU_LINKER=${CARGO_TARGET_X86_64_UNKNOWN_LINUX_GNU_LINKER:-x86_64-linux-gnu-gcc}
      cross_build x86_64-unknown-linux-gnu "$CARGO_TARGET_X86_64_UNKNOWN_LINUX_GNU_LINKER" stopgo linux64 so linux x86_64-linux
    fi
    if command -v x86_64-w64-mingw32-gcc >/dev/null 2>&1; then
      # bindgen (in fmi-sys) parses the FMI headers with clang for the
      # target, and clang does not find the compiler's own headers of the
      # mingw-w64 gcc (mm_malloc.h) by itself.
      : "${BINDGEN_EXTRA_CLANG_ARGS_x86_64_pc_windows_gnu:=-isystem $(x86_64-w64-mingw32-gcc -print-file-name=include)}"
      export BINDGEN_EXTRA_CLANG_ARGS_x86_64_pc_windows_gnu
    fi
    cross_build x86_64-pc-windows-gnu x86_64-w64-mingw32-gcc stopgo win64 dll windows x86_64-windows
    ;;
  Darwin)
    # Both Mac architectures into one universal darwin64/stopgo.dylib (FMI
    # 2), and each into its own folder (FMI 3).
    other=x86_64-apple-darwin other3=x86_64-darwin
    [ "$arch" = x86_64 ] && other=aarch64-apple-darwin other3=aarch64-darwin
    if has_rust_target "$other"; then
      cargo build --release -q -p stopgo-fmu --lib --target "$other"
      stage_binary stopgo-fmi3 "$other3" dylib "$target/$other/release/libstopgo_fmu.dylib"
    fi
    if has_rust_target "$other" && command -v lipo >/dev/null 2>&1; then
      lipo -create "$target/release/libstopgo_fmu.dylib" \
        "$target/$other/release/libstopgo_fmu.dylib" \
        -output "$target/fmu/stage/stopgo/binaries/darwin64/stopgo.dylib"
    else
      note "darwin64/stopgo.dylib is $arch only: no Rust target $other (rustup target add $other) or no lipo"
    fi
    ;;
esac

# Each FMU: the description, then a zip whose bytes depend on its contents only.
# stopgo.fmu last: tests/python/conftest.py takes the last line.
fmus=$(for fmu in $staged; do [ "$fmu" = stopgo ] || echo "$fmu"; done)
case "$staged" in *" stopgo "*) fmus="$fmus stopgo" ;; esac
for fmu in $fmus; do
  stage=$target/fmu/stage/$fmu
  version=()
  [ "$fmu" = stopgo-fmi3 ] && version=(--fmi3)
  "$target/release/stopgo-fmu-description" ${version[@]+"${version[@]}"} "$stage"
  "$python" - "$stage" "$target/fmu/$fmu.fmu" <<'PY'
import os, sys, zipfile
stage, fmu = sys.argv[1], sys.argv[2]
tmp = fmu + ".tmp"
with zipfile.ZipFile(tmp, "w", zipfile.ZIP_DEFLATED) as z:
    for root, dirs, files in os.walk(stage):
        dirs.sort()
        for name in sorted(files):
            path = os.path.join(root, name)
            arc = os.path.relpath(path, stage).replace(os.sep, "/")
            # A fixed date makes the archive depend on its contents only.
            info = zipfile.ZipInfo(arc, date_time=(2020, 1, 1, 0, 0, 0))
            info.compress_type = zipfile.ZIP_DEFLATED
            info.external_attr = 0o644 << 16
            with open(path, "rb") as f:
                z.writestr(info, f.read())
os.replace(tmp, fmu)
PY
  echo "$target/fmu/$fmu.fmu"
done
