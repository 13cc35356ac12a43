"""Where the upstream description lives: the `example-robot-data` package (PyPI, cmeel layout).

The paper's robot, ANYmal B carrying a Kinova Jaco2 j2s6s200, ships there as
`anymal_b_simple_description/robots/anymal-kinova.urdf` with its SRDF and meshes.
Nothing is fetched over the network: the package must be installed (`make .venv` does it).
"""

from __future__ import annotations

import importlib.metadata
import xml.etree.ElementTree as ET
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path

DISTRIBUTION = "example-robot-data"
PACKAGE_URI = "package://example-robot-data/"
URDF_RELPATH = "robots/anymal_b_simple_description/robots/anymal-kinova.urdf"
SRDF_RELPATH = "robots/anymal_b_simple_description/srdf/anymal-kinova.srdf"
STANDING_STATE = "standing_with_arm_up"


@dataclass(frozen=True)
class Upstream:
    """Paths into the installed example-robot-data and its version."""

    root: Path  # the folder that `package://example-robot-data/` names
    version: str

    @property
    def urdf(self) -> Path:
        return self.root / URDF_RELPATH

    @property
    def srdf(self) -> Path:
        return self.root / SRDF_RELPATH

    def resolve(self, uri: str) -> Path:
        """Maps a `package://example-robot-data/...` URI to a file path."""
        if not uri.startswith(PACKAGE_URI):
            raise ValueError(f"not an example-robot-data URI: {uri!r}")
        return self.root / uri[len(PACKAGE_URI) :]


@lru_cache(maxsize=1)
def locate() -> Upstream:
    """Finds the installed example-robot-data; a clear error when it is missing."""
    try:
        dist = importlib.metadata.distribution(DISTRIBUTION)
    except importlib.metadata.PackageNotFoundError as e:
        raise RuntimeError(
            f"the robot description package {DISTRIBUTION!r} is not installed; run `make .venv`"
        ) from e
    root = Path(str(dist.locate_file("cmeel.prefix/share/example-robot-data")))
    up = Upstream(root=root, version=dist.version)
    if not up.urdf.is_file():
        raise RuntimeError(f"{DISTRIBUTION} {dist.version} has no {URDF_RELPATH} under {root}")
    return up


@dataclass(frozen=True)
class GroupState:
    """An SRDF `group_state`: the floating base pose and joint values by name."""

    name: str
    base_xyz: tuple[float, float, float]
    base_quat_xyzw: tuple[float, float, float, float]
    joints: dict[str, float]


def read_group_state(srdf: Path, name: str = STANDING_STATE) -> GroupState:
    """Reads one named `group_state` of an SRDF (the root joint value is x y z qx qy qz qw)."""
    root = ET.parse(srdf).getroot()
    for state in root.iter("group_state"):
        if state.get("name") != name:
            continue
        base = None
        joints: dict[str, float] = {}
        for joint in state.iter("joint"):
            values = [float(x) for x in joint.get("value", "").split()]
            if len(values) == 7:
                base = values
            elif len(values) == 1:
                joints[joint.get("name")] = values[0]
            else:
                raise ValueError(f"{srdf}: group_state {name!r}: bad value for {joint.get('name')}")
        if base is None:
            raise ValueError(f"{srdf}: group_state {name!r} has no floating root joint value")
        return GroupState(name, tuple(base[:3]), tuple(base[3:]), joints)
    raise ValueError(f"{srdf}: no group_state named {name!r}")
