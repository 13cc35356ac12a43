"""The behaviours' config checks, shared: one line naming the section and the field."""

from __future__ import annotations


def require_positive(config, section: str, names) -> None:
    """ValueError naming `section.name` for the first of `names` that is not > 0 (NaN too)."""
    for name in names:
        value = getattr(config, name)
        if not value > 0:
            raise ValueError(f"{section}.{name}: must be > 0, got {value}")
