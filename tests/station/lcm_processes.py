"""The two-process LCM tests' helpers: channel prefixes unique per test, commands started with
their output logged and killed (their whole process group) on the way out, lcm-logger."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import uuid
from contextlib import contextmanager
from pathlib import Path


def _lcm_logger() -> Path:
    """The lcm-logger binary of the lcm wheel (not its Python wrapper, which would outlive a kill)."""
    import lcm

    return Path(lcm.__file__).resolve().parents[1] / "bin" / "lcm-logger"


LOGGER = _lcm_logger()


def _prefix(tag: str) -> str:
    return f"T{os.getpid()}_{uuid.uuid4().hex[:6]}_{tag}_"


@contextmanager
def processes(tmp_path: Path):
    """Starts commands (logging each to a file) and kills every one of them on the way out.

    Each runs in its own session, so killing its process group ends whatever it started too."""
    started: list[tuple[subprocess.Popen, Path]] = []

    def start(name: str, *command: str) -> subprocess.Popen:
        log = tmp_path / f"{name}.log"
        with log.open("w") as out:
            proc = subprocess.Popen(
                command, stdout=out, stderr=subprocess.STDOUT, start_new_session=True
            )
        started.append((proc, log))
        return proc

    try:
        yield start
    finally:
        for proc, _ in started:
            if proc.poll() is None:
                _kill_group(proc)
        for proc, _ in started:
            proc.wait(timeout=10)


def _kill_group(proc: subprocess.Popen) -> None:
    try:
        os.killpg(proc.pid, signal.SIGKILL)  # the group this test created for it
    except ProcessLookupError:
        pass


def _alma(*args: str) -> tuple[str, ...]:
    """An alma command of the LCM link at real-time priority (as a robot's control processes
    run) where that is allowed: on a shared 2-core machine, real time needs it."""
    return (sys.executable, "-m", "alma", *args, "--rt-priority", "10")


def _stop(proc: subprocess.Popen, timeout: float = 10.0) -> None:
    """SIGTERM (robot-sim and lcm-logger exit cleanly on it), then wait."""
    proc.terminate()
    proc.wait(timeout=timeout)


def _tail(tmp_path: Path, name: str) -> str:
    path = tmp_path / f"{name}.log"
    return path.read_text()[-3000:] if path.exists() else ""
