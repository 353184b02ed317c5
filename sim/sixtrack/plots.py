"""Figures of one six-track run, in the style of the paper's Figures 7, 9, 13 and 15."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

from sim.sixtrack.planner import Plan
from sim.sixtrack.run import SLIP_WINDOW_S, Log, slip_norms, window_norm

PAIRS = (("front", 0, 1), ("middle", 2, 3), ("rear", 4, 5))


def error_norms(log: Log, title: str, path: Path) -> None:
    """Flipper end-point error norms per pair (left, right) and the CoM error norm over time."""
    e_leg = np.linalg.norm(log.ends - log.ends_des, axis=2)
    e_com = np.linalg.norm(log.pos - log.com_des, axis=1)
    fig, axes = plt.subplots(4, 1, figsize=(8, 9), sharex=True)
    for ax, (name, left, right) in zip(axes, PAIRS, strict=False):
        ax.plot(log.t, e_leg[:, left], label=f"leg {left + 1} (left)")
        ax.plot(log.t, e_leg[:, right], label=f"leg {right + 1} (right)")
        ax.set_ylabel(f"{name} |e| [m]")
        ax.legend(loc="upper right", fontsize=8)
        ax.grid(alpha=0.3)
    axes[3].plot(log.t, e_com, color="k")
    axes[3].set_ylabel("CoM |e| [m]")
    axes[3].set_xlabel("t [s]")
    axes[3].grid(alpha=0.3)
    fig.suptitle(title)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def trajectory(log: Log, plan: Plan, title: str, path: Path) -> None:
    """Top view: the height map, the planned route, the CoM and the six end points."""
    fig, ax = plt.subplots(figsize=(8, 5))
    hm = plan.hmap
    n, m = hm.z.shape
    extent = (hm.x0, hm.x0 + (n - 1) * hm.res, hm.y0, hm.y0 + (m - 1) * hm.res)
    im = ax.imshow(hm.z.T, origin="lower", extent=extent, cmap="Greys", alpha=0.6)
    fig.colorbar(im, ax=ax, label="terrain height [m]")
    ax.plot(plan.xy[:, 0], plan.xy[:, 1], "b--", lw=1, label="planned route")
    for i in range(log.ends.shape[1]):
        ax.plot(log.ends[:, i, 0], log.ends[:, i, 1], lw=0.7, alpha=0.8)
    ax.plot(log.pos[:, 0], log.pos[:, 1], "k", lw=1.5, label="CoM")
    ax.set_aspect("equal")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.legend(loc="best", fontsize=8)
    ax.set_title(title)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def motion(log: Log, title: str, path: Path) -> None:
    """Forward speed, yaw rate, and slip, skid and flipper scrub norms over time (the paper's Figures 16-17)."""
    yaw = log.rpy[:, 2]
    fwd = log.vel[:, 0] * np.cos(yaw) + log.vel[:, 1] * np.sin(yaw)
    slip_norm, skid_norm = slip_norms(log.slip)
    fig, axes = plt.subplots(3, 1, figsize=(8, 6), sharex=True)
    axes[0].plot(log.t, fwd)
    axes[0].plot(log.t, 0.5 * (log.cmd[:, 0] + log.cmd[:, 1]), alpha=0.6, label="belt command (mean)")
    axes[0].set_ylabel("v [m/s]")
    axes[0].legend(fontsize=8)
    axes[1].plot(log.t, log.omega_z)
    axes[1].set_ylabel("yaw rate [rad/s]")
    t_win = log.t[len(log.t) - len(slip_norm) :]
    axes[2].plot(t_win, slip_norm, label="slip (along the belts)")
    axes[2].plot(t_win, skid_norm, alpha=0.7, label="skid (across)")
    axes[2].plot(t_win, window_norm(log.scrub), alpha=0.7, label="flipper scrub (along, from their rotation)")
    axes[2].legend(fontsize=8)
    axes[2].set_ylabel(f"[m / {SLIP_WINDOW_S:g} s]")
    axes[2].set_xlabel("t [s]")
    for ax in axes:
        ax.grid(alpha=0.3)
    fig.suptitle(title)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def snapshot_strip(paths: list[Path], out: Path, labels: list[str] | None = None) -> None:
    """The rendered snapshots side by side, each under its label (``labels``: one per path)."""
    labels = labels if labels is not None else [""] * len(paths)
    if len(labels) != len(paths):
        raise ValueError(f"snapshot_strip: {len(paths)} snapshots but {len(labels)} labels")
    shots = [(plt.imread(p), label) for p, label in zip(paths, labels, strict=True) if p.is_file()]
    if not shots:
        return
    fig, axes = plt.subplots(1, len(shots), figsize=(3.2 * len(shots), 2.6))
    for ax, (img, label) in zip(np.atleast_1d(axes), shots, strict=True):
        ax.imshow(img)
        ax.set_title(label, fontsize=8)
        ax.axis("off")
    fig.tight_layout()
    fig.savefig(out, dpi=110)
    plt.close(fig)
    for p in paths:
        p.unlink(missing_ok=True)
