#!/usr/bin/env bash
# Builds the FMI 2.0 co-simulation FMU target/fmu/stopgo.fmu (or
# $CARGO_TARGET_DIR/fmu/stopgo.fmu) and prints its path:
#   bash fmu/build.sh
# The release cdylib becomes binaries/linux64/stopgo.so; modelDescription.xml
# and documentation/index.html are written from the variable table by the
# stopgo-fmu-description binary, so they always match the library. Needs only
# cargo and python3 (its zipfile module); quick when nothing changed.
set -euo pipefail
cd "$(dirname "$0")/.."
target=${CARGO_TARGET_DIR:-$PWD/target}
case "$(uname -s)-$(uname -m)" in
  Linux-x86_64) platform=linux64 ;;
  *) echo "fmu/build.sh: only linux64 (Linux x86_64) is packaged, not $(uname -s)-$(uname -m)" >&2; exit 1 ;;
esac

cargo build --release -q -p stopgo-fmu

stage=$target/fmu/stage
rm -rf "$stage"
mkdir -p "$stage/binaries/$platform"
cp "$target/release/libstopgo_fmu.so" "$stage/binaries/$platform/stopgo.so"
"$target/release/stopgo-fmu-description" "$stage"

fmu=$target/fmu/stopgo.fmu
python3 - "$stage" "$fmu" <<'PY'
import os, sys, zipfile
stage, fmu = sys.argv[1], sys.argv[2]
tmp = fmu + ".tmp"
with zipfile.ZipFile(tmp, "w", zipfile.ZIP_DEFLATED) as z:
    for root, _, files in sorted(os.walk(stage)):
        for name in sorted(files):
            path = os.path.join(root, name)
            arc = os.path.relpath(path, stage)
            # A fixed date makes the archive depend on its contents only.
            info = zipfile.ZipInfo(arc, date_time=(2020, 1, 1, 0, 0, 0))
            info.compress_type = zipfile.ZIP_DEFLATED
            info.external_attr = 0o644 << 16
            with open(path, "rb") as f:
                z.writestr(info, f.read())
os.replace(tmp, fmu)
PY
echo "$fmu"
