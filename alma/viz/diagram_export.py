"""The diagram's picture: Graphviz text made deterministic (`canonical_dot`), and the `.dot` /
`.svg` files `alma diagram` and `alma run` write (the committed `diagrams/`)."""

from __future__ import annotations

import re
import shutil
import subprocess
from pathlib import Path


def canonical_dot(dot: str) -> str:
    """Graphviz text made independent of the process that drew it.

    Drake names graph elements after system ids, which count every system the process ever
    created (`_ID`, `clusterID…`, `clustersID…`, `sID`), and orders edges by them. Ids are
    renumbered by first appearance and each run of edge lines is sorted.
    """
    ids: dict[str, int] = {}

    def rename(m: re.Match) -> str:
        return m.group(1) + str(ids.setdefault(m.group(2), len(ids)))

    text = re.sub(
        r"(\b_|\bclusters?|\bs|\bdrakelcminterface)(\d+)", rename, dot
    )  # (the last: an LCM's address)
    out, edges = [], []
    for line in text.splitlines():
        if " -> " in line:
            edges.append(line)
            continue
        out += sorted(edges) + [line]
        edges = []
    return "\n".join(out + sorted(edges)) + "\n"


def diagram_dot(diagram, max_depth: int = 2) -> str:
    return canonical_dot(diagram.GetGraphvizString(max_depth=max_depth))


def write_diagram(diagram, out_dir: Path, name: str) -> tuple[Path, Path | None]:
    """Writes NAME.dot and, when Graphviz `dot` is installed, NAME.svg."""
    out_dir.mkdir(parents=True, exist_ok=True)
    dot_path = out_dir / f"{name}.dot"
    dot_text = diagram_dot(diagram)
    dot_path.write_text(dot_text)
    exe = shutil.which("dot")
    if exe is None:
        return dot_path, None
    svg_path = out_dir / f"{name}.svg"
    svg = subprocess.run(
        [exe, "-Tsvg"], input=dot_text.encode(), capture_output=True, check=True
    ).stdout
    svg_path.write_bytes(svg)
    return dot_path, svg_path
