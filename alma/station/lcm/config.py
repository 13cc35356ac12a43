"""`LcmConfig`: the scenario's `lcm:` block, read by the LCM station and `alma robot-sim` alike.

The three channels are `<channel_prefix>STATE` (robot → controller, `robot_state_t`),
`<channel_prefix>COMMAND` (controller → robot, `joint_command_t`) and
`<channel_prefix>STATUS` (controller → anyone, `controller_status_t`). A distinct prefix
per robot (or per test) keeps several sessions on one LCM network apart.
"""

# No `from __future__ import annotations`: Drake's typed YAML reads the field types at run time.
from dataclasses import dataclass

# LCM's default multicast group; ttl=0 keeps the traffic on this machine.
DEFAULT_LCM_URL = "udpm://239.255.76.67:7667?ttl=0"


@dataclass
class LcmConfig:
    """The LCM hardware interface (`backend: lcm`) and its simulated robot (`alma robot-sim`)."""

    url: str = DEFAULT_LCM_URL
    channel_prefix: str = "ALMA_"
    state_rate_hz: float = 400.0  # robot-sim publishes its state at this rate
    # Controller side: no valid state for longer than this (s) → damping mode.
    max_state_age_s: float = 0.02
    # Robot side: no valid command for longer than this (s) → joint damping on its own.
    command_timeout_s: float = 0.02
    # Joint damping (N·m·s/rad) of both sides' safe modes: τ = −kd q̇.
    damping_kd_leg: float = 5.0
    damping_kd_arm: float = 1.0
    # The controller waits this long (wall-clock s) for the robot's first valid state.
    first_state_timeout_s: float = 60.0
    # The robot has its own state estimator and sends its base pose and twist with the raw
    # sensors (robot-sim: the simulated truth). Needed by `estimation: !TrueState {}`; with
    # `!Filter` the controller side estimates the base from the raw IMU and encoders.
    robot_base_estimate: bool = False
    # Lock step in simulated time, for measuring the link apart from the machine's load (tests,
    # benchmarks; never a real robot): robot-sim waits, after each state it sends, for the
    # command that answers it, and the controller's clock is the robot's state stamps.
    lockstep: bool = False

    def problems(self) -> "list[tuple[str, str]]":
        """(field, problem) pairs for values that cannot work; empty when all is well."""
        out = []
        if not self.url:
            out.append(("lcm.url", "must not be empty"))
        for name in (
            "state_rate_hz",
            "max_state_age_s",
            "command_timeout_s",
            "first_state_timeout_s",
        ):
            if not getattr(self, name) > 0:
                out.append((f"lcm.{name}", f"must be > 0, got {getattr(self, name)}"))
        for name in ("damping_kd_leg", "damping_kd_arm"):
            if not getattr(self, name) >= 0:
                out.append((f"lcm.{name}", f"must be >= 0, got {getattr(self, name)}"))
        return out


@dataclass(frozen=True)
class Channels:
    state: str
    command: str
    status: str

    @classmethod
    def from_config(cls, config: LcmConfig) -> "Channels":
        p = config.channel_prefix
        return cls(state=f"{p}STATE", command=f"{p}COMMAND", status=f"{p}STATUS")
