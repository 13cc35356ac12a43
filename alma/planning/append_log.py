"""`AppendLog`: an append-only record whose copy costs O(1) in its length.

The planner's runtime is Context abstract state, deep-copied at every update and every Context
clone. Its run records (`PlannerDiagnostics.com_solve_times`, `.early_touchdowns`, the gait
schedule's `switch_log`) only ever grow, so a plain list made each update cost more than the last
(found by `experiments/soak.py`). An `AppendLog` is a view of the first `n` items of a list
shared by all of its copies: a copy shares the list and the count, an append extends the shared
list in place when this copy is at its end, and otherwise (another copy appended first: two
Contexts stepped apart) forks the list's first `n` items. Items are never changed once appended,
so each copy sees exactly what a private list would hold. Items must be immutable (numbers,
frozen dataclasses, tuples).
"""

from __future__ import annotations

import copy
from collections.abc import Iterable, Iterator, Sequence


def clone(obj):
    """A shallow copy of a plain object (its `__dict__`), without `copy.copy`'s reduce protocol:
    the planner's runtime is copied twice per update, field by field (`__deepcopy__`s)."""
    new = object.__new__(type(obj))
    new.__dict__.update(obj.__dict__)
    return new


def copy_fields(obj, shared, shallow, own, memo):
    """A deep copy of `obj` field by field: `shared` fields (never mutated) and None kept,
    `shallow` ones (containers of shared values) copied one level, `own` ones by their own
    `__deepcopy__`, the rest by `copy.deepcopy`."""
    new = clone(obj)
    d = new.__dict__
    for key, value in obj.__dict__.items():
        if key in shared or value is None:
            continue
        if key in own:
            d[key] = value.__deepcopy__(memo)
        elif key in shallow:
            d[key] = copy.copy(value)
        else:
            d[key] = copy.deepcopy(value, memo)
    return new


class AppendLog(Sequence):
    __slots__ = ("_items", "_n")

    def __init__(self, items: Iterable = ()):
        self._items = list(items)
        self._n = len(self._items)

    def append(self, item) -> None:
        if len(self._items) != self._n:  # another copy appended past our end: fork our prefix
            self._items = self._items[: self._n]
        self._items.append(item)
        self._n += 1

    def __len__(self) -> int:
        return self._n

    def __getitem__(self, i):
        if isinstance(i, slice):
            return self._items[: self._n][i]
        if i < 0:
            i += self._n
        if not 0 <= i < self._n:
            raise IndexError("AppendLog index out of range")
        return self._items[i]

    def __iter__(self) -> Iterator:
        items, n = self._items, self._n
        return (items[i] for i in range(n))

    def __eq__(self, other) -> bool:
        if isinstance(other, (AppendLog, list, tuple)):
            return len(self) == len(other) and all(a == b for a, b in zip(self, other))
        return NotImplemented

    __hash__ = None

    def __repr__(self) -> str:
        return f"AppendLog({list(self)!r})"

    def __copy__(self) -> AppendLog:
        new = AppendLog.__new__(AppendLog)
        new._items, new._n = self._items, self._n
        return new

    def __deepcopy__(self, memo) -> AppendLog:  # the items are immutable: share them
        return self.__copy__()

    def __getstate__(self):  # pickling (worker processes): the items of this copy alone
        return list(self)

    def __setstate__(self, items) -> None:
        self._items = list(items)
        self._n = len(self._items)
