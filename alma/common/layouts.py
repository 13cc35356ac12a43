"""Named layouts of the vectors that cross ports or sit in a system's discrete state: every entry
is read by name, from its one definition here, never by a numeric offset elsewhere.

A `Layout` is an ordered list of named blocks (name, size); `layout["name"]` is the block's
slice, `layout.size` the vector's length, `layout.pack(...)` assembles a vector from the blocks
and `layout.view(x)` reads it by name. Named groups span consecutive blocks (λ's `feet`).
Scalar-only layouts also give a Drake `namedview` (`pydrake.common.containers`).

    λ (`contact_forces`, the contact-force estimator's; the WBC's `contact_wrenches` alike):
        [f_LF (3), f_RF (3), f_LH (3), f_RH (3), gripper moment (3), gripper force (3)]
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence

import numpy as np
from pydrake.common.containers import namedview


class Layout:
    """Named blocks of a vector, in order (see the module docstring)."""

    def __init__(
        self,
        name: str,
        blocks: Sequence[tuple[str, int]],
        groups: Mapping[str, Sequence[str]] | None = None,
    ):
        self.name = name
        self._slices: dict[str, slice] = {}
        start = 0
        for block, size in blocks:
            if block in self._slices or size < 1:
                raise ValueError(f"layout {name}: block {block!r} repeated or of size {size}")
            self._slices[block] = slice(start, start + size)
            start += size
        self.size = start
        self.names = tuple(self._slices)
        for group, members in (groups or {}).items():
            s = [self._slices[m] for m in members]
            if any(a.stop != b.start for a, b in zip(s, s[1:])):
                raise ValueError(f"layout {name}: group {group!r} is not contiguous")
            self._slices[group] = slice(s[0].start, s[-1].stop)

    def __getitem__(self, name: str) -> slice:
        try:
            return self._slices[name]
        except KeyError:
            raise KeyError(
                f"layout {self.name} has no block {name!r} (known: {', '.join(self._slices)})"
            ) from None

    def __len__(self) -> int:
        return self.size

    def index(self, name: str) -> int:
        """The index of a one-entry block."""
        s = self[name]
        if s.stop - s.start != 1:
            raise ValueError(f"layout {self.name}: block {name!r} has {s.stop - s.start} entries")
        return s.start

    def pack(self, **blocks) -> np.ndarray:
        """The vector of the given blocks (every block of the layout, scalars or arrays)."""
        missing = set(self.names) - set(blocks)
        if missing or set(blocks) - set(self.names):
            raise ValueError(f"layout {self.name}: pack needs exactly {', '.join(self.names)}")
        out = np.empty(self.size)
        for name in self.names:
            out[self[name]] = blocks[name]
        return out

    def view(self, x) -> dict[str, np.ndarray]:
        """Block name -> view into x (no copy)."""
        x = np.asarray(x)
        if x.shape[0] != self.size:
            raise ValueError(f"layout {self.name}: {x.shape[0]} entries, expected {self.size}")
        return {name: x[s] for name, s in self._slices.items()}

    def namedview(self):
        """A `pydrake.common.containers.namedview` class of a scalar-only layout."""
        if any(s.stop - s.start != 1 for s in (self._slices[n] for n in self.names)):
            raise ValueError(f"layout {self.name}: a namedview needs one-entry blocks")
        return namedview(self.name, self.names)


FEET = ("LF", "RF", "LH", "RH")

#: λ: the contact forces of the feet and the gripper's wrench [moment; force] (18).
LAMBDA = Layout(
    "contact_forces",
    [*((leg, 3) for leg in FEET), ("gripper_moment", 3), ("gripper_force", 3)],
    groups={"feet": FEET, "gripper": ("gripper_moment", "gripper_force")},
)

#: A wrench [moment; force] (the WBC's `gripper_wrench_ref`, a meter's `wrench`).
WRENCH = Layout("wrench", [("moment", 3), ("force", 3)])

#: A pose [p (3); q wxyz (4)] (the `BodyPoseMeter`'s per-body rows).
POSE = Layout("pose", [("position", 3), ("quaternion", 4)])

#: The door behaviour's outputs, held in its discrete state after the `DoorState` (`DOOR_STATE`).
DOOR_COMMANDS = Layout(
    "door_commands",
    [
        ("twist_command", 6),
        ("mode_command", 1),
        ("wrench_command", 6),
        ("base_velocity_command", 3),
        ("gait_command", 1),
    ],
)

#: `DoorState`'s scalars, then its walking origin, R_WG0, the servo offset, the last error and the
#: gripper's position at the unlock's start.
DOOR_SCALARS = (
    "phase",
    "t_phase",
    "theta",
    "force",
    "integral",
    "v_des",
    "v_along",
    "walk",
    "walked",
    "t_push",
    "line_integral",
    "t_approach",
    "t_unlock",
    "t_unlocked",
    "handle_turn",
    "travel",
)
DOOR_STATE = Layout(
    "door_state",
    [
        *((n, 1) for n in DOOR_SCALARS),
        ("walk_origin", 3),
        ("R_WG0", 9),
        ("offset", 6),
        ("has_error", 1),
        ("error", 6),
        ("p_WG0", 3),
    ],
    groups={"scalars": DOOR_SCALARS},
)

#: Force-triggered walking's discrete state.
FORCE_WALKING_STATE = Layout(
    "force_walking_state", [("force", 2), ("command", 3), ("walking", 1), ("quiet_since", 1)]
)
#: Its `status` output.
FORCE_WALKING_STATUS = Layout(
    "force_walking_status", [("walking", 1), ("force_norm", 1), ("fx", 1), ("fy", 1)]
)

#: The reach governor's discrete state, also its `diagnostics` output (`planning/reach_limit.py`):
#: the governed command [vx, vy, ω_z], the scale s applied, |r_IS − r_IW| and the band it is kept
#: in, the first time s < 1 (−1: never), the time spent limited and the rejected input ticks.
REACH_GOVERNOR_STATE = Layout(
    "reach_governor_state",
    [
        ("command", 3),
        ("scale", 1),
        ("distance", 1),
        ("limit_outer", 1),
        ("limit_inner", 1),
        ("first_limited_s", 1),
        ("limited_time_s", 1),
        ("rejected_ticks", 1),
    ],
)

#: The gamepad's discrete state: the command, the toggles (with each button's previous value) and
#: the gripper twist of arm mode.
GAMEPAD_STATE = Layout(
    "gamepad_state",
    [
        ("base_velocity", 3),
        ("gait", 1),
        ("previous_a", 1),
        ("arm_mode", 1),
        ("previous_b", 1),
        ("frame", 1),
        ("previous_x", 1),
        ("gripper_twist", 6),
    ],
)


def declare_block_outputs(system, state_index, offset: int, layout: Layout) -> None:
    """One vector output port per block of `layout`, named after it, reading that block of the
    system's discrete state `state_index`, which holds `layout` from `offset` on."""
    ticket = {system.discrete_state_ticket(state_index)}
    for name in layout.names:
        block = layout[name]
        rows = slice(offset + block.start, offset + block.stop)
        system.DeclareVectorOutputPort(
            name,
            rows.stop - rows.start,
            lambda c, o, rows=rows: o.SetFromVector(
                c.get_discrete_state(state_index).get_value()[rows]
            ),
            prerequisites_of_calc=ticket,
        )
