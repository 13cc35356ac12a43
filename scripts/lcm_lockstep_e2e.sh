#!/bin/bash
# Issue 15's LCM end-to-end figure, apart from the machine's load: `alma robot-sim` and
# `alma run --backend lcm` as two processes over udpm:// in lock step (simulated time), the
# state estimator on the controller side; gripper_circle for 6 s against the direct run.
#   bash scripts/lcm_lockstep_e2e.sh [OUT_DIR]
set -e
cd "$(dirname "$0")/.."
PY=${PYTHON:-.venv/bin/python}
P=LSE$$_
OUT=${1:-out/lcm_lockstep_e2e}
mkdir -p "$OUT"
$PY -m alma robot-sim gripper_circle --channel-prefix $P --duration 30 --lockstep \
    --summary "$OUT/robot.json" > "$OUT/robot.log" 2>&1 &
ROBOT=$!
trap 'kill -TERM $ROBOT 2>/dev/null || true' EXIT
$PY -m alma run gripper_circle --backend lcm --channel-prefix $P --duration 6 --lockstep \
    --metrics "$OUT/lcm.json" > "$OUT/controller.log" 2>&1
kill -TERM $ROBOT
wait $ROBOT || true
$PY -m alma run gripper_circle --duration 6 --metrics "$OUT/direct.json" > "$OUT/direct.log" 2>&1
$PY - "$OUT" <<'PY'
import json
import sys

out = sys.argv[1]
lcm, direct, robot = (json.load(open(f"{out}/{n}.json")) for n in ("lcm", "direct", "robot"))
e_lcm, e_direct = lcm["gripper_rms_error_m"], direct["gripper_rms_error_m"]
print(f"gripper_rms_error_m: lcm {e_lcm:.6g}, direct {e_direct:.6g}, ratio {e_lcm / e_direct:.3f}")
print(
    f"lcm_ticks {lcm['lcm_ticks']}, damping {lcm['lcm_damping_ticks']}, "
    f"wall-clock ticks {lcm['lcm_fallback_ticks']}, fell {lcm['fell']}; robot: "
    f"lockstep_timeouts {robot['lockstep_timeouts']}, resends {robot['lockstep_resends']}"
)
PY
