#!/usr/bin/env bash
# Installs the FMU importers that tests/python/test_fmu_importers.py runs
# beside fmpy: libcosim (libcosimpy) and Ecos (ecospy, which needs Debian's
# libtbb12), into the venv given as the only argument. Quick when they are
# there. scripts/test.sh calls it; a failure here fails the suite (the tests
# never skip a missing importer).
set -euo pipefail
cd "$(dirname "$0")/.."
venv=${1:?usage: scripts/fmu_importers.sh VENV}
if ! dpkg -s libtbb12 >/dev/null 2>&1; then
  apt-get update -qq
  DEBIAN_FRONTEND=noninteractive apt-get install -y -qq libtbb12 >/dev/null
fi
if ! "$venv/bin/python" -c 'import libcosimpy, ecospy' 2>/dev/null; then
  "$venv/bin/pip" install -q --disable-pip-version-check -r tests/python/requirements-importers.txt
fi
# Both must load their native libraries, not only import.
"$venv/bin/python" -c 'import libcosimpy.CosimExecution, ecospy.EcosSimulation'
