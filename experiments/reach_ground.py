"""Reach with torso orientation adaptation (Sec. IV-B, Fig. 3): ground targets in front of
and beside the robot, reached with and without the adaptation task (eq. 3).

    python -m experiments.reach_ground [--out out/reach_ground]

Writes metrics.json with the mean gripper-to-target distance per target in each variant and
`reach_gain_m` (mean distance without − with adaptation; the paper reports +15 cm).
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np

from alma.control.terms import DynamicsTerms
from alma.control.wbc_config import _default_gains
from alma.robot.model import load_robot_model
from alma.run import RunOptions, run
from alma.scenario import load_scenario

# Hold windows (s) of the two targets in alma/scenarios/reach_ground.yaml.
WINDOWS = ((4.0, 6.0), (10.0, 12.0))


def reach_distances(adaptation: bool, record: Path | None = None) -> list[float]:
    """Mean gripper-to-target distance in each target's hold window."""
    scenario = load_scenario("reach_ground")
    if not adaptation:
        scenario.controller.torso_adaptation = False
        scenario.controller.gains["torso_orientation"] = _default_gains()["torso_orientation"]
    result = run(scenario, RunOptions(record=record))
    built, ctx = result.built, result.simulator.get_context()
    log = built.state_log.FindLog(ctx)
    X, t = log.data(), log.sample_times()
    ref = built.logs["gripper_ref"].FindLog(ctx).data()
    plant, _, model = load_robot_model()
    terms = DynamicsTerms(plant, model)
    out = []
    for lo, hi in WINDOWS:
        ks = np.nonzero((t >= lo) & (t <= hi))[0][::10]
        d = [np.linalg.norm(terms.update(X[: model.nq, k], X[model.nq :, k]).X_WG.translation() - ref[:3, k]) for k in ks]
        out.append(float(np.mean(d)))
    return out


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--out", default="out/reach_ground")
    args = p.parse_args(argv)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    with_a = reach_distances(True, out / "replay_with_adaptation.html")
    without = reach_distances(False, out / "replay_without_adaptation.html")
    metrics = {
        "distance_with_adaptation_m": with_a,
        "distance_without_adaptation_m": without,
        "reach_gain_front_m": without[0] - with_a[0],
        "reach_gain_side_m": without[1] - with_a[1],
        "reach_gain_m": float(np.mean(without) - np.mean(with_a)),
    }
    (out / "metrics.json").write_text(json.dumps(metrics, indent=2) + "\n")
    print(json.dumps(metrics, indent=2))
    print(f"wrote {out / 'metrics.json'}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
