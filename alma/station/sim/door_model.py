"""A spring-loaded hinged door as SDFormat, from a few numbers (the scenario's `door:` block).

The model's frame D sits on the floor at the middle of the doorway: x is the direction the door
opens to (a push door), y to the left, z up. Bodies, in this order:

- `frame`: the door frame (two posts and a lintel, visual only), welded to the world by the
  scene object (`attach: world`);
- `leaf`: the door leaf on the revolute joint `hinge` (axis vertical, at the hinge-side post),
  with a torsional spring (`spring_stiffness` about `spring_reference`) and viscous damping —
  Drake's parser turns them into a `RevoluteSpring` and the joint's damping. The joint angle is
  the opening angle (0 closed, > 0 open, whichever side the hinge is on); the lower limit 0 is
  the door stop.
- `lever`: the handle, on the revolute joint `handle_hinge` (axis the leaf's normal, at the
  spindle `handle_length` from the grasp point towards the free edge), with a return spring
  (`handle_stiffness` about `handle_spring_reference`: < 0 preloads it against its rest stop)
  and damping. Its angle φ is 0 at rest and > 0 pushed down, up to `handle_max_angle_deg`.

The latch (`latched: true`): the leaf cannot open until the handle has turned past
`unlock_angle_deg`. SDFormat has no such constraint; `door_latch.DoorLatch` (a LeafSystem of the
sim station) applies it on the hinge as a stiff one-sided spring-damper while its latch state,
in its Context, says latched (see there).

The handle sits on the robot's side (−x face) of the leaf, `handle_inset` from the free edge,
`handle_height` above the floor; its grasp frame `handle` (on the lever) has x into the door (the
push direction) and z up, so a gripper frame G welded onto it points its x at the door.

`models/door.sdf` is `door_sdf(DoorModel())` (a test keeps it so).
"""

# No `from __future__ import annotations`: yaml_load_typed reads these field types at runtime.

import math
from dataclasses import dataclass


@dataclass
class DoorModel:
    """The door's physical parameters (the simulator's; the controller is not told them)."""

    width: float = 0.9  # m, the leaf (the doorway's clear width)
    height: float = 2.0  # m
    thickness: float = 0.04  # m
    leaf_mass: float = 8.0  # kg (uniform)
    hinge: str = "left"  # "left" | "right", seen from the robot (looking along +x)
    hinge_stiffness: float = 5.0  # N·m/rad: the closing spring
    hinge_damping: float = 2.0  # N·m·s/rad
    spring_reference: float = 0.0  # rad: the spring's rest angle (< 0 preloads the closed door)
    max_angle_deg: float = 110.0  # the opening limit
    handle_height: float = 0.85  # m above the floor
    handle_inset: float = 0.1  # m from the free edge
    handle_standoff: float = 0.06  # m from the leaf's face to the grasp point
    # The lever handle and the latch (door_latch.DoorLatch).
    handle_length: float = 0.07  # m: spindle to grasp point (the spindle towards the free edge)
    handle_mass: float = 0.3  # kg
    handle_stiffness: float = 1.5  # N·m/rad: the handle's return spring ...
    handle_spring_reference: float = -0.4  # rad: ... about this angle (< 0: preloaded at rest)
    # N·m·s/rad: the handle's friction; it also keeps the closing gripper's capture spring
    # (1.6 N·m at its last 0.008 rad) from swinging the light lever off its stop before the weld
    handle_damping: float = 1.0
    handle_max_angle_deg: float = 40.0  # the lever's lower stop
    latched: bool = True  # the leaf is held closed until the handle turns past the unlock angle
    unlock_angle_deg: float = 25.0
    latch_stiffness: float = 20000.0  # N·m/rad: the latch's one-sided spring on the hinge ...
    latch_damping: float = 300.0  # N·m·s/rad: ... and damper (while θ > 0)

    def problems(self) -> list[tuple[str, str]]:
        out = []
        for name in (
            "width",
            "height",
            "thickness",
            "leaf_mass",
            "handle_height",
            "handle_standoff",
            "handle_length",
            "handle_mass",
        ):
            if not getattr(self, name) > 0:
                out.append((name, f"must be > 0, got {getattr(self, name)}"))
        if self.hinge not in ("left", "right"):
            out.append(("hinge", f"must be left or right, got {self.hinge!r}"))
        if self.hinge_stiffness < 0 or self.hinge_damping < 0:
            out.append(("hinge_stiffness", "stiffness and damping must be >= 0"))
        if not 0 < self.handle_inset < self.width:
            out.append(("handle_inset", f"must be in (0, width), got {self.handle_inset}"))
        if not 0 < self.max_angle_deg <= 180:
            out.append(("max_angle_deg", f"must be in (0, 180], got {self.max_angle_deg}"))
        if self.handle_inset - self.handle_length <= 0:
            out.append(("handle_length", "must be < handle_inset (the spindle is on the leaf)"))
        for name in ("handle_stiffness", "handle_damping", "latch_stiffness", "latch_damping"):
            if not getattr(self, name) >= 0:
                out.append((name, f"must be >= 0, got {getattr(self, name)}"))
        if self.handle_spring_reference > 0:
            out.append(("handle_spring_reference", "must be <= 0 (the spring holds it at rest)"))
        a, u = self.handle_max_angle_deg, self.unlock_angle_deg
        if not 0 < a < 90:
            out.append(("handle_max_angle_deg", f"must be in (0, 90), got {a}"))
        if not 0 < u < a:
            out.append(("unlock_angle_deg", f"must be in (0, handle_max_angle_deg), got {u}"))
        return out

    @property
    def handle_radius(self) -> float:
        """Distance of the handle's grasp point from the hinge axis."""
        r = self.width - self.handle_inset
        return math.hypot(r, self.thickness / 2 + self.handle_standoff)


def _box_inertia(m: float, a: float, b: float, c: float) -> tuple[float, float, float]:
    return m * (b * b + c * c) / 12, m * (a * a + c * c) / 12, m * (a * a + b * b) / 12


def door_sdf(d: DoorModel) -> str:
    """The SDFormat text of the door `d` (model name `door`)."""
    s = 1.0 if d.hinge == "left" else -1.0  # the leaf extends towards −s·y from the hinge
    w, h, t = d.width, d.height, d.thickness
    hinge_y = s * w / 2
    ixx, iyy, izz = _box_inertia(d.leaf_mass, t, w, h)
    post = 0.06
    # Leaf frame L: on the hinge axis at the floor, axes as D's when closed.
    leaf_c = (0.0, -s * w / 2, h / 2)
    handle = (-(t / 2 + d.handle_standoff), -s * (w - d.handle_inset), d.handle_height)
    spindle_y = handle[1] - s * d.handle_length  # the lever's axis, nearer the free edge
    lever = d.handle_length + 0.03
    lever_i = d.handle_mass * lever * lever / 12  # about its centre, across the bar
    f = lambda *v: " ".join(f"{x:.6g}" for x in v)  # noqa: E731
    return f"""<?xml version="1.0"?>
<!-- Generated by alma/station/sim/door_model.py (door_sdf): a spring-loaded hinged push door.
     width {w:g} m, hinge {d.hinge}, spring {d.hinge_stiffness:g} N·m/rad, damping {d.hinge_damping:g} N·m·s/rad.
     Lever handle: {d.handle_length:g} m, spring {d.handle_stiffness:g} N·m/rad
     about {d.handle_spring_reference:g} rad; latch {"on" if d.latched else "off"}
     (door_latch.DoorLatch), unlocks past {d.unlock_angle_deg:g} deg. -->
<sdf version="1.9">
  <model name="door">
    <link name="frame">
      <inertial><mass>10</mass><inertia><ixx>1</ixx><iyy>1</iyy><izz>1</izz><ixy>0</ixy><ixz>0</ixz><iyz>0</iyz></inertia></inertial>
      <visual name="hinge_post">
        <pose>{f(0, hinge_y + s * post / 2, h / 2, 0, 0, 0)}</pose>
        <geometry><box><size>{f(post, post, h)}</size></box></geometry>
        <material><diffuse>0.45 0.4 0.35 1</diffuse></material>
      </visual>
      <visual name="latch_post">
        <pose>{f(0, -hinge_y - s * post / 2, h / 2, 0, 0, 0)}</pose>
        <geometry><box><size>{f(post, post, h)}</size></box></geometry>
        <material><diffuse>0.45 0.4 0.35 1</diffuse></material>
      </visual>
      <visual name="lintel">
        <pose>{f(0, 0, h + post / 2, 0, 0, 0)}</pose>
        <geometry><box><size>{f(post, w + 2 * post, post)}</size></box></geometry>
        <material><diffuse>0.45 0.4 0.35 1</diffuse></material>
      </visual>
    </link>
    <link name="leaf">
      <pose>{f(0, hinge_y, 0, 0, 0, 0)}</pose>
      <inertial>
        <pose>{f(*leaf_c, 0, 0, 0)}</pose>
        <mass>{d.leaf_mass:g}</mass>
        <inertia><ixx>{ixx:.6g}</ixx><iyy>{iyy:.6g}</iyy><izz>{izz:.6g}</izz><ixy>0</ixy><ixz>0</ixz><iyz>0</iyz></inertia>
      </inertial>
      <visual name="leaf">
        <pose>{f(*leaf_c, 0, 0, 0)}</pose>
        <geometry><box><size>{f(t, w, h)}</size></box></geometry>
        <material><diffuse>0.72 0.62 0.48 1</diffuse></material>
      </visual>
      <collision name="leaf">
        <pose>{f(*leaf_c, 0, 0, 0)}</pose>
        <geometry><box><size>{f(t, w, h)}</size></box></geometry>
      </collision>
      <visual name="handle_standoff">
        <pose>{f(handle[0] / 2, spindle_y, handle[2], 0, 1.5708, 0)}</pose>
        <geometry><cylinder><radius>0.008</radius><length>{-handle[0]:.6g}</length></cylinder></geometry>
        <material><diffuse>0.85 0.65 0.1 1</diffuse></material>
      </visual>
    </link>
    <link name="lever">
      <pose>{f(handle[0], hinge_y + spindle_y, handle[2], 0, 0, 0)}</pose>
      <inertial>
        <pose>{f(0, s * lever / 2, 0, 0, 0, 0)}</pose>
        <mass>{d.handle_mass:g}</mass>
        <inertia><ixx>{lever_i:.6g}</ixx><iyy>1e-05</iyy><izz>{lever_i:.6g}</izz>
          <ixy>0</ixy><ixz>0</ixz><iyz>0</iyz></inertia>
      </inertial>
      <visual name="handle_bar">
        <pose>{f(0, s * lever / 2, 0, 0, 0, 0)}</pose>
        <geometry><box><size>{f(0.024, lever, 0.024)}</size></box></geometry>
        <material><diffuse>0.85 0.65 0.1 1</diffuse></material>
      </visual>
    </link>
    <frame name="handle" attached_to="lever">
      <pose>{f(0, s * d.handle_length, 0, 0, 0, 0)}</pose>
    </frame>
    <joint name="handle_hinge" type="revolute">
      <parent>leaf</parent>
      <child>lever</child>
      <axis>
        <xyz expressed_in="__model__">{f(-s, 0, 0)}</xyz>
        <limit><lower>0</lower><upper>{math.radians(d.handle_max_angle_deg):.6g}</upper></limit>
        <dynamics>
          <damping>{d.handle_damping:g}</damping>
          <spring_reference>{d.handle_spring_reference:g}</spring_reference>
          <spring_stiffness>{d.handle_stiffness:g}</spring_stiffness>
        </dynamics>
      </axis>
    </joint>
    <joint name="hinge" type="revolute">
      <parent>frame</parent>
      <child>leaf</child>
      <axis>
        <xyz expressed_in="__model__">0 0 {s:g}</xyz>
        <limit><lower>0</lower><upper>{math.radians(d.max_angle_deg):.6g}</upper></limit>
        <dynamics>
          <damping>{d.hinge_damping:g}</damping>
          <spring_reference>{d.spring_reference:g}</spring_reference>
          <spring_stiffness>{d.hinge_stiffness:g}</spring_stiffness>
        </dynamics>
      </axis>
    </joint>
  </model>
</sdf>
"""
