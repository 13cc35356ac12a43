"""The LCM message types of the hardware interface (package `alma_lcmt`).

The `.lcm` files here are the source; `alma_lcmt/` holds the Python that `lcm-gen` made from
them, committed, and `tests/station/test_lcm_types.py` fails when it is stale. Regenerate
with `make lcmtypes` (which calls `generate`). Other languages (Java for `lcm-spy`, C++ for a
robot-side bridge) come from the same files: see the README's "LCM / hardware".
"""

from __future__ import annotations

import shutil
import subprocess
import sys
from pathlib import Path

from alma.station.lcmtypes.alma_lcmt import controller_status_t, joint_command_t, robot_state_t

LCMTYPES_DIR = Path(__file__).resolve().parent
PACKAGE = "alma_lcmt"
TYPES = (robot_state_t, joint_command_t, controller_status_t)

__all__ = [
    "controller_status_t",
    "joint_command_t",
    "robot_state_t",
    "TYPES",
    "lcm_sources",
    "generate",
    "lcm_gen_executable",
    "lcm_jar",
]


def lcm_sources() -> list[Path]:
    return sorted(LCMTYPES_DIR.glob("*.lcm"))


def lcm_gen_executable() -> str:
    """`lcm-gen` from the `lcm` wheel of this interpreter's environment (else from PATH)."""
    here = Path(sys.executable).parent / "lcm-gen"
    found = str(here) if here.is_file() else shutil.which("lcm-gen")
    if found is None:
        raise FileNotFoundError("lcm-gen not found: install the `lcm` package (requirements.txt)")
    return found


def lcm_jar() -> Path:
    """lcm.jar of the `lcm` wheel (lcm-spy and the Java runtime of LCM)."""
    import lcm

    jar = Path(lcm.__file__).resolve().parents[1] / "share" / "java" / "lcm.jar"
    if not jar.is_file():
        raise FileNotFoundError(f"{jar}: lcm.jar not found in the lcm wheel")
    return jar


def generate(out_dir: Path = LCMTYPES_DIR, language: str = "python") -> Path:
    """Runs lcm-gen on every .lcm file; returns the folder holding the `alma_lcmt` package.

    `language` is "python" (into `out_dir/alma_lcmt/`) or "java" (sources under
    `out_dir/alma_lcmt/`, for compiling against lcm.jar).
    """
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    flags = (
        ["-p", "--ppath", str(out_dir)] if language == "python" else ["-j", "--jpath", str(out_dir)]
    )
    subprocess.run(
        [lcm_gen_executable(), *flags, *map(str, lcm_sources())], check=True, capture_output=True
    )
    return out_dir
