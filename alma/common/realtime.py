"""Process settings for running controllers in a Python loop at their real rate, and the
machine a timing ran on."""

from __future__ import annotations

import gc
import os
import platform


def freeze_heap() -> None:
    """Collect once, then move every live object to the cyclic GC's permanent generation.

    A built diagram holds a large graph of Python objects (systems, ports, bindings); left in
    the collected generations, every generation-2 collection traverses all of it and stalls
    the control loop for milliseconds. After `gc.freeze()` collections see only what the
    loop itself allocates (`alma bench wbc` shows the effect on the p99 tick)."""
    gc.collect()
    gc.freeze()


def machine() -> str:
    """The processor, core count and Python version timings are printed with."""
    cpu = platform.processor() or platform.machine()
    return f"{cpu}, {os.cpu_count()} cores, Python {platform.python_version()}"
