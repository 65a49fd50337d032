#!/bin/sh
# Run the SocketCAN (vcan-marked) HIL tests inside the ../shared/vcan-vm guest, which has a
# real vcan0 (this machine's kernel has no SocketCAN).  From the repo root, after the venv at
# .venv has the project installed.  Fails unless the vcan tests actually ran and passed:
# a run where they were all skipped (no vcan0 in the guest) is a failure too.
# MSIC_VCAN_RESIDENT=1 adds the resident-move test (slow and variable in the emulator).
set -u
cd "$(dirname "$0")/.." || exit 2
VM="${VCAN_VM:-../shared/vcan-vm/run}"
if [ ! -x "$VM" ]; then
    echo "vcan_tests: $VM not found (expected ../shared beside the repo)" >&2
    exit 2
fi
report=".vcan-junit-$$.xml"   # in the repo: the guest writes to this machine's disk
trap 'rm -f "$report"' EXIT
"$VM" --timeout 900 -- env MSIC_VCAN_RESIDENT="${MSIC_VCAN_RESIDENT:-}" .venv/bin/pytest -p no:xdist -m vcan -q -rs --durations=0 tests/test_hil_vcan.py \
    --junitxml="$report"
status=$?
if [ "$status" -ne 0 ]; then
    echo "vcan_tests: failed (exit $status)" >&2
    exit "$status"
fi
# junit: tests="N" skipped="S"; require at least one test that ran (not skipped)
ran=$(.venv/bin/python - "$report" <<'PY'
import sys, xml.etree.ElementTree as ET
root = ET.parse(sys.argv[1]).getroot()
suites = [root] if root.tag == "testsuite" else list(root)
print(sum(int(s.get("tests", 0)) - int(s.get("skipped", 0)) - int(s.get("errors", 0))
          - int(s.get("failures", 0)) for s in suites))
PY
)
if [ "${ran:-0}" -lt 1 ]; then
    echo "vcan_tests: no vcan test ran (all skipped?) - vcan0 missing in the guest" >&2
    exit 1
fi
echo "vcan_tests: $ran vcan test(s) passed in the guest"
