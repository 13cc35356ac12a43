"""`alma bench all`: one run of every benchmark, JSON + Markdown + the README block."""

from __future__ import annotations

import json

import pytest

from alma.bench_report import BEGIN, END, update_readme
from alma.cli import main


def test_bench_all_writes_json_markdown_and_the_readme_block(tmp_path, capsys):
    readme = tmp_path / "README.md"
    readme.write_text(f"# x\n\n## Performance\n\n{BEGIN}\nold\n{END}\n\n## Next\n")
    rc = main(
        [
            "bench",
            "all",
            "--quick",
            "--json",
            str(tmp_path / "b.json"),
            "--markdown",
            str(tmp_path / "b.md"),
            "--readme",
            str(readme),
        ]
    )
    assert rc == 0
    data = json.loads((tmp_path / "b.json").read_text())
    assert data["wbc"]["tick_median_us"] > 0 and data["planner"]["replan_median_ms"] > 0
    assert data["sim"]["stand"]["real_time_factor_median"] > 0
    table = (tmp_path / "b.md").read_text()
    assert "**tick**" in table and "real-time factor" in table
    text = readme.read_text()
    assert "old" not in text and table in text and text.endswith("## Next\n")


def test_readme_without_the_block_is_an_error(tmp_path):
    p = tmp_path / "R.md"
    p.write_text("no block")
    with pytest.raises(ValueError, match="bench:begin"):
        update_readme(p, "t")
