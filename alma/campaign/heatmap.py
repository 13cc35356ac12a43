"""Heat maps of a campaign: the success rate over payload × push impulse, one map per scenario."""

from __future__ import annotations

from pathlib import Path

import matplotlib
import matplotlib.pyplot as plt
import numpy as np

from alma.campaign.trials import Envelope


def success_grid(
    payload: np.ndarray, impulse: np.ndarray, ok: np.ndarray, p_edges, i_edges
) -> tuple[np.ndarray, np.ndarray]:
    """(successes, trials) per cell, [payload bin, impulse bin]; the last bin of each axis is
    closed (a draw at the range's upper end counts in it)."""
    shape = (len(p_edges) - 1, len(i_edges) - 1)
    n, k = np.zeros(shape, int), np.zeros(shape, int)
    ip = np.clip(np.searchsorted(p_edges, payload, side="right") - 1, 0, shape[0] - 1)
    ii = np.clip(np.searchsorted(i_edges, impulse, side="right") - 1, 0, shape[1] - 1)
    np.add.at(n, (ip, ii), 1)
    np.add.at(k, (ip, ii), np.asarray(ok, bool).astype(int))
    return k, n


def nominal_push_band(env: Envelope) -> tuple[float, float]:
    """The smallest and largest nominal push impulse over directions and phases (N·s)."""
    limits = [env.nominal_push_fraction * m.impulse_ns for m in env.push_margins]
    return (min(limits), max(limits)) if limits else (0.0, 0.0)


def plot_heatmaps(out: Path, trials: list[dict], ok: list[bool], env: Envelope) -> Path | None:
    """campaign_heatmap.png: per scenario, the success rate per (payload, push impulse) cell with
    its k/n; dashed, the nominal payload bound and the nominal push band (80 % of the smallest
    and of the largest measured margin)."""
    matplotlib.use("Agg")
    names = sorted({t["scenario"] for t in trials})
    if not names:
        return None
    p_edges = np.linspace(env.payload_kg.lo, env.payload_kg.hi, 6)
    i_edges = np.linspace(env.push_impulse_ns.lo, env.push_impulse_ns.hi, 7)
    lo, hi = nominal_push_band(env)
    fig, axes = plt.subplots(
        1,
        len(names),
        figsize=(3.6 * len(names), 3.6),
        squeeze=False,
        sharey=True,
        layout="constrained",
    )
    okv = np.asarray(ok, bool)
    for ax, name in zip(axes[0], names):
        sel = np.array([t["scenario"] == name for t in trials])
        payload = np.array([t["payload_kg"] for t in trials])[sel]
        impulse = np.array([t["push_impulse_ns"] for t in trials])[sel]
        k, n = success_grid(payload, impulse, okv[sel], p_edges, i_edges)
        with np.errstate(invalid="ignore", divide="ignore"):
            rate = np.where(n > 0, k / np.maximum(n, 1), np.nan)
        im = ax.pcolormesh(p_edges, i_edges, rate.T, cmap="RdYlGn", vmin=0.0, vmax=1.0)
        for a in range(n.shape[0]):
            for b in range(n.shape[1]):
                if n[a, b]:
                    x = 0.5 * (p_edges[a] + p_edges[a + 1])
                    y = 0.5 * (i_edges[b] + i_edges[b + 1])
                    ax.text(x, y, f"{k[a, b]}/{n[a, b]}", ha="center", va="center", fontsize=7)
        ax.axvline(env.nominal_payload_max_kg, color="k", lw=0.9, ls="--")
        for y in (lo, hi):
            ax.axhline(y, color="k", lw=0.9, ls="--")
        ax.set_title(f"{name} ({int(sel.sum())} trials)", fontsize=9)
        ax.set_xlabel("unmodelled payload (kg)")
    axes[0][0].set_ylabel("push impulse (N·s)")
    fig.colorbar(im, ax=axes[0].tolist(), label="success rate", shrink=0.9)
    path = out / "campaign_heatmap.png"
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path
