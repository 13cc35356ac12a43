"""Index constants of the state estimator's vectors (`estimator_layout`), resolved once: slices
of the nominal state x, of the error state δ, of the memory [x, P, book] and of the book, shared
by the prediction (`state_estimator`) and the stance update (`stance_update`)."""

from __future__ import annotations

import numpy as np

from alma.estimation.estimator_layout import BOOK, ERROR, MEMORY, NOMINAL, STATUS

I3 = np.eye(3)
P, V, TH = ERROR.slice("p"), ERROR.slice("v"), ERROR.slice("theta")
BA, BG = ERROR.slice("b_a"), ERROR.slice("b_g")
C0 = ERROR.slice("c").start
XP, XV, XR = NOMINAL.slice("p"), NOMINAL.slice("v"), NOMINAL.slice("R")
XC, XBA, XBG = NOMINAL.slice("c"), NOMINAL.slice("b_a"), NOMINAL.slice("b_g")
MX, MP, MB = MEMORY.slice("x"), MEMORY.slice("P"), MEMORY.slice("book")
B = {
    name: BOOK.index(name)
    for name in BOOK.names
    if BOOK.slice(name).stop - BOOK.slice(name).start == 1
}
ST, LAST_IMU = BOOK.slice("stance_time"), BOOK.slice("last_imu")
LAST_Q, LAST_QD, SLIPPED = (
    BOOK.slice("last_q_j"),
    BOOK.slice("last_qd_j"),
    BOOK.slice("slipped_now"),
)
STATUS_FROM_BOOK = np.array([B.get(name, 0) for name in STATUS.names])  # (feet_in_stance: computed)
FEET_IN_STANCE = STATUS.index("feet_in_stance")


def foot(i: int) -> slice:
    """Foot i's contact point c_i in δ."""
    return slice(C0 + 3 * i, C0 + 3 * i + 3)
