"""`alma bench planner` runs (tiny sizes) and writes its JSON keys; no timing is asserted."""

import json
import math

from alma.cli import main


def test_bench_planner_writes_the_json_keys(tmp_path, capsys):
    out = tmp_path / "planner.json"
    rc = main(
        [
            "bench",
            "planner",
            "--replans",
            "3",
            "--horizons",
            "0.5",
            "1",
            "--trot-duration",
            "0.05",
            "--foothold-calls",
            "3",
            "--json",
            str(out),
        ]
    )
    assert rc == 0
    assert "headline" in capsys.readouterr().out
    r = json.loads(out.read_text())
    for key in ("replan_median_ms", "replan_p99_ms", "trot_real_time_factor"):
        assert isinstance(r[key], float) and math.isfinite(r[key]), key
    assert r["replan_horizon_cycles"] == 1.0
    for case, rows in r["horizon_sweep"].items():
        assert [x["cycles"] for x in rows] == [0.5, 1.0], case
        assert all(x["replans"] == 3 and x["variables"] > 0 for x in rows)
    assert set(r["foothold_qp"]) == {"one_leg", "two_legs"}
    assert r["trot_loop"]["com_replans"] >= 1 and not r["trot_loop"]["fell"]
