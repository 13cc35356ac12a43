"""`AppendLog`: every copy reads exactly what a private list would hold, and a copy is O(1)."""

import copy
import pickle

from hypothesis import given
from hypothesis import strategies as st

from alma.planning.append_log import AppendLog
from alma.planning.diagnostics import PlannerDiagnostics

# A program: (op, copy index, value); op 0 appends value to copy i, op 1 copies copy i.
OPS = st.lists(
    st.tuples(st.sampled_from([0, 1]), st.integers(0, 7), st.integers(-5, 5)), max_size=60
)


@given(OPS)
def test_copies_behave_as_private_lists(ops):
    logs, lists = [AppendLog()], [[]]
    for op, i, value in ops:
        i %= len(logs)
        if op == 0:
            logs[i].append(value)
            lists[i].append(value)
        else:
            logs.append(copy.deepcopy(logs[i]) if value % 2 else copy.copy(logs[i]))
            lists.append(list(lists[i]))
        for log, ref in zip(logs, lists):
            assert list(log) == ref and len(log) == len(ref) and log == ref
            if ref:
                assert log[-1] == ref[-1] and log[0] == ref[0] and log[1:] == ref[1:]


def test_a_copy_shares_the_items_and_does_not_grow_with_the_log():
    log = AppendLog(range(10_000))
    twin = copy.deepcopy(log)
    assert twin._items is log._items and twin == log
    twin.append(-1)  # at the end: in place, still shared
    assert twin._items is log._items and len(log) == 10_000 and log[-1] == 9_999
    log.append(7)  # behind the shared end: forks its own prefix
    assert log._items is not twin._items and log[-1] == 7 and twin[-1] == -1


def test_pickle_keeps_only_this_copys_items():
    log = AppendLog([1, 2])
    twin = copy.copy(log)
    twin.append(3)
    assert pickle.loads(pickle.dumps(log)) == [1, 2]
    assert pickle.loads(pickle.dumps(twin)) == [1, 2, 3]


def test_diagnostics_copy_is_independent():
    d = PlannerDiagnostics()
    d.com_solve_times.append(0.002)
    e = copy.deepcopy(d)
    e.com_solve_times.append(0.004)
    assert d.summary()["com_plan_solve_ms_median"] == 2.0
    assert e.summary()["com_plan_solve_ms_median"] == 3.0
