"""Benchmark of the hierarchical QP on random problems shaped like ALMA's whole-body controller.

    python -m alma.control.hqp_bench [--problems 200] [--repeat 5] [--seed 0]

ξ = [u̇ (24: base 6, legs 12, arm 6); λ (3 per foot in contact, + 6 if the gripper is in
contact)], so n = 24 + 3·n_feet (+6). The tasks follow Table I of the paper:

* level 0: floating-base equations of motion (6 rows) and no-contact-motion (rows of J_s) as
  equalities; torque limits (18 joints, upper and lower → 36 rows) and per foot a 4-sided
  friction pyramid plus a minimum normal force (5 rows) as inequalities;
* level 1: COM xy (2), torso height (1), torso angular (3), swing feet (3 each), gripper
  motion (6; a 6-row gripper wrench task instead when the gripper is in contact), torso
  orientation adaptation (3) — equalities on u̇ only;
* level 2: contact force minimisation, λ = 0 (rows = size of λ).

Data are random but dynamically consistent: a feasible ξ₀ is drawn first (positive normal
forces inside the friction cones, torques inside the limits with a margin), the level-0
right-hand sides are generated from it, and the level-1 references are ξ₀'s task values
plus noise (so level 1 is conflicting and rank-deficient, like real motion tasks).
Every solver is timed on the same problems in the same run, interleaved.
"""

from __future__ import annotations

import argparse
import platform
import time
from importlib.metadata import version

import numpy as np

from alma.control.hqp import HierarchicalQP, Task

N_U, N_JOINTS = 24, 18
LEG_COLS = [list(range(6 + 3 * i, 9 + 3 * i)) for i in range(4)]
ARM_COLS = list(range(18, 24))


def _jac(rng, rows, cols):
    """Random Jacobian rows acting on the base (6) and on the given joint columns only."""
    J = np.zeros((rows, N_U))
    J[:, :6] = rng.standard_normal((rows, 6))
    J[:, cols] = rng.standard_normal((rows, len(cols)))
    return J


def build_problem(
    rng: np.random.Generator,
    n_feet: int = 4,
    gripper_contact: bool = False,
    mu: float = 0.6,
    f_min: float = 10.0,
):
    """Return (levels, n) for one random, feasible ALMA-shaped problem."""
    feet = list(range(n_feet))
    n_lam = 3 * n_feet + (6 if gripper_contact else 0)
    n = N_U + n_lam
    L = rng.standard_normal((N_U, N_U)) * 0.3
    Mass = L @ L.T + np.diag(np.r_[np.full(3, 40.0), np.full(3, 2.0), np.full(18, 0.5)])
    hvec = rng.standard_normal(N_U) * 5.0
    hvec[2] += 40.0 * 9.81
    Js = np.concatenate(
        [_jac(rng, 3, LEG_COLS[i]) for i in feet]
        + ([_jac(rng, 6, ARM_COLS)] if gripper_contact else [])
    )
    # a feasible ξ0 = [u̇0; λ0]
    u0 = rng.standard_normal(N_U) * 0.5
    lam0 = []
    for _ in feet:
        fz = rng.uniform(60.0, 200.0)
        lam0 += [rng.uniform(-0.5, 0.5) * mu * fz, rng.uniform(-0.5, 0.5) * mu * fz, fz]
    if gripper_contact:
        lam0 += list(rng.standard_normal(6) * 5.0)
    lam0 = np.asarray(lam0)
    xi0 = np.r_[u0, lam0]
    # level 0
    A_eom = np.hstack([Mass[:6], -Js[:, :6].T])
    A_ncm = np.hstack([Js, np.zeros((Js.shape[0], n_lam))])
    T = np.hstack([Mass[6:], -Js[:, 6:].T])  # τ = T ξ + h_j
    tau0 = T @ xi0 + hvec[6:]
    tau_max = np.abs(tau0) + rng.uniform(20.0, 60.0, N_JOINTS)
    C_tau = np.vstack([T, -T])
    d_tau = np.r_[tau_max - hvec[6:], tau_max + hvec[6:]]
    C_fc = np.zeros((5 * n_feet, n))
    for j, _ in enumerate(feet):
        c = N_U + 3 * j
        C_fc[5 * j : 5 * j + 5, c : c + 3] = [
            [1, 0, -mu],
            [-1, 0, -mu],
            [0, 1, -mu],
            [0, -1, -mu],
            [0, 0, -1],
        ]
    d_fc = np.tile([0.0, 0.0, 0.0, 0.0, -f_min], n_feet)
    # joint_speed_limits: ±q̈_j ≤ (v_max ∓ q̇_j)/Δt, bounds about ξ0's q̈ (some active)
    C_v = np.zeros((2 * N_JOINTS, n))
    C_v[np.arange(N_JOINTS), 6 + np.arange(N_JOINTS)] = 1.0
    C_v[N_JOINTS + np.arange(N_JOINTS), 6 + np.arange(N_JOINTS)] = -1.0
    margin = rng.uniform(0.0, 2.0, 2 * N_JOINTS)
    d_v = np.r_[u0[6:], -u0[6:]] + margin
    level0 = [
        Task("equations_of_motion", A=A_eom, b=A_eom @ xi0),
        Task("no_contact_motion", A=A_ncm, b=A_ncm @ xi0),
        Task("torque_limits", C=C_tau, d=d_tau),
        Task("joint_speed_limits", C=C_v, d=d_v),
        Task("friction_cone", C=C_fc, d=d_fc),
    ]
    # level 1: motion tasks on u̇ (plus gripper wrench on λ when in contact)
    all_cols = list(range(6, N_U))
    rows = [
        ("com_xy", _jac(rng, 2, all_cols)),
        ("torso_height", _jac(rng, 1, [])),
        ("torso_angular", _jac(rng, 3, [])),
        ("torso_adaptation", _jac(rng, 3, [])),
    ]
    rows += [(f"swing_foot_{i}", _jac(rng, 3, LEG_COLS[i])) for i in range(n_feet, 4)]
    if not gripper_contact:
        rows.append(("gripper_motion", _jac(rng, 6, ARM_COLS)))
    level1 = []
    for name, J in rows:
        A = np.hstack([J, np.zeros((J.shape[0], n_lam))])
        level1.append(Task(name, A=A, b=A @ xi0 + 0.2 * rng.standard_normal(J.shape[0])))
    if gripper_contact:
        S = np.zeros((6, n))
        S[:, n - 6 :] = np.eye(6)
        level1.append(Task("gripper_wrench", A=S, b=S @ xi0 + rng.standard_normal(6)))
    S = np.zeros((n_lam, n))
    S[:, N_U:] = np.eye(n_lam)
    level2 = [Task("contact_force_min", A=S, b=np.zeros(n_lam))]
    return [level0, level1, level2], n


def stack_levels(levels):
    """One Task per level (what a controller that assembles its rows per level passes)."""
    out = []
    for k, level in enumerate(levels):
        n = level[0].n
        A = np.vstack([t.A for t in level])
        b = np.concatenate([t.b for t in level])
        C = np.vstack([t.C for t in level])
        d = np.concatenate([t.d for t in level])
        out.append(
            [
                Task(
                    f"level{k}",
                    A=A if A.shape[0] else None,
                    b=b if A.shape[0] else None,
                    C=C if C.shape[0] else None,
                    d=d if C.shape[0] else None,
                )
            ]
        )
        assert out[-1][0].n == n
    return out


def _stats(x):
    x = np.asarray(x) * 1e6
    return np.median(x), np.percentile(x, 99)


def _environment() -> str:

    cpu = platform.processor() or platform.machine()
    try:
        with open("/proc/cpuinfo") as fh:
            cpu = next(ln.split(":", 1)[1].strip() for ln in fh if ln.startswith("model name"))
    except (OSError, StopIteration):
        pass
    pkgs = ", ".join(f"{p} {version(p)}" for p in ("numpy", "scipy", "quadprog", "daqp"))
    return f"python {platform.python_version()}, {pkgs}; CPU: {cpu}"


def run(
    problems=200, repeat=5, seed=0, scenarios=None, solvers=("quadprog", "daqp"), stacked=False
):
    print(_environment())
    print("times per level and total per solve(), wall clock incl. Python overhead [µs]")
    scenarios = scenarios or [
        ("4 feet (n=36)", 4, False),
        ("2 feet, trot (n=30)", 2, False),
        ("4 feet + gripper contact (n=42)", 4, True),
    ]
    for title, n_feet, grip in scenarios:
        rng = np.random.default_rng(seed)
        probs = [build_problem(rng, n_feet, grip) for _ in range(problems)]
        if stacked:
            probs = [(stack_levels(lv), n) for lv, n in probs]
        n = probs[0][1]
        for fast in (True, False):
            hqps = {s: HierarchicalQP(n, solver=s, fast_paths=fast) for s in solvers}
            tot = {s: [] for s in solvers}
            lev = {s: [[] for _ in range(3)] for s in solvers}
            paths = {s: {} for s in solvers}
            worst_diff, fails = 0.0, 0
            for levels, _ in probs:
                xs = {}
                for _ in range(repeat):
                    for s in solvers:  # interleaved, same problem
                        t0 = time.perf_counter()
                        res = hqps[s].solve(levels)
                        tot[s].append(time.perf_counter() - t0)
                        fails += not res.ok
                        for i, rep in enumerate(res.levels):
                            lev[s][i].append(rep.time_s)
                            key = f"L{i}:{rep.path or rep.status}"
                            paths[s][key] = paths[s].get(key, 0) + 1
                        xs[s] = res.xi
                if len(solvers) > 1:
                    worst_diff = max(
                        worst_diff, float(np.max(np.abs(xs[solvers[0]] - xs[solvers[1]])))
                    )
            print(
                f"\n== {title}, fast_paths={fast}: {problems} problems x {repeat} solves,"
                f" failures={fails}, max|Δξ| between solvers={worst_diff:.2e}"
            )
            print(
                f"   {'solver':9s} {'level0 med/p99':>16s} {'level1 med/p99':>16s} "
                f"{'level2 med/p99':>16s} {'total med/p99 [µs]':>20s}"
            )
            for s in solvers:
                cells = ["%7.1f/%7.1f" % _stats(lev[s][i]) for i in range(3)]
                print(
                    f"   {s:9s} "
                    + " ".join(f"{c:>16s}" for c in cells)
                    + f" {'%8.1f/%8.1f' % _stats(tot[s]):>20s}"
                )
            if len(solvers) == 2:
                a, b = (np.median(tot[s]) for s in solvers)
                print(f"   median total {solvers[0]}/{solvers[1]} = {a / b:.2f}")
            for s in solvers:
                print(
                    f"   paths ({s}): " + ", ".join(f"{k}={v}" for k, v in sorted(paths[s].items()))
                )


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--problems", type=int, default=200)
    ap.add_argument("--repeat", type=int, default=5)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument(
        "--stacked",
        action="store_true",
        help="pass one pre-stacked Task per level instead of one per task",
    )
    args = ap.parse_args(argv)
    run(args.problems, args.repeat, args.seed, stacked=args.stacked)


if __name__ == "__main__":
    main()
