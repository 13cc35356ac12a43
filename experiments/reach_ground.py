"""The reach experiment on the `reach_ground` scenario; renamed `reach_torso_adaptation`
(experiments/reach_torso_adaptation.py), kept so `python -m experiments.reach_ground` and
`reach_distances` still work.

    python -m experiments.reach_ground [--out out/reach_ground] [--short]
"""

from __future__ import annotations

from pathlib import Path

from experiments import reach_torso_adaptation as _reach


def reach_distances(adaptation: bool, record: Path | None = None) -> list[float]:
    """Mean gripper-to-target distance in each target's hold window of `reach_ground`."""
    return _reach.reach_distances(adaptation, record, "reach_ground")


def main(argv=None) -> int:
    args = _reach.parser(__doc__).parse_args(argv)
    return _reach.main(["--out", args.out or "out/reach_ground", "--scenario", args.scenario or "reach_ground"]
                       + (["--short"] if args.short else []))


if __name__ == "__main__":
    raise SystemExit(main())
