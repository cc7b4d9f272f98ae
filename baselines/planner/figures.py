"""Paper-style figures of a Plan (matplotlib, Agg): shaded bands where a hand grasps."""
from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from .variables import HANDS  # noqa: E402

_AXES = ("x", "y", "z")
_COLORS = ("tab:red", "tab:blue", "goldenrod")  # the paper's x, y, z colours (Fig. 14)


def _bands(ax, t, contact, color="tab:blue"):
    """Shade the time spans where contact is True."""
    c = np.asarray(contact, dtype=int)
    edges = np.flatnonzero(np.diff(np.concatenate([[0], c, [0]])))
    for a, b in zip(edges[::2], edges[1::2]):
        ax.axvspan(t[a], t[min(b, len(t) - 1)], color=color, alpha=0.12, lw=0)


def _lines(ax, t, y, labels, ylabel):
    for k in range(y.shape[1]):
        ax.plot(t, y[:, k], color=_COLORS[k % 3], label=labels[k])
    ax.set_ylabel(ylabel)
    ax.grid(alpha=0.3)


def _save(fig, path: Path) -> Path:
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def _stacked(t, panels, both, title: str, path: Path) -> Path:
    """Two panels over time (y, labels, ylabel each), green bands where both hands hold."""
    fig, axs = plt.subplots(2, 1, figsize=(8, 6), sharex=True)
    for ax, (y, labels, ylabel) in zip(axs, panels):
        _lines(ax, t, y, labels, ylabel)
        _bands(ax, t, both, "tab:green")
        ax.legend(loc="best", fontsize=8)
    axs[-1].set_xlabel("t [s]")
    fig.suptitle(title)
    return _save(fig, path)


def save_figures(plan, out_dir: str | Path, rate_hz: float = 200.0) -> list[Path]:
    """Write torso.png, hands.png, accelerations.png and top_view.png into out_dir; return the paths."""
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    S = plan.sample_rate(rate_hz)
    t = S["t"]
    both = S["contact_left"] & S["contact_right"]
    paths = []

    paths.append(_stacked(t, [(S["r"], [f"r_{a}" for a in _AXES], "CoM position [m]"),
                              (S["rpy"], ["roll", "pitch", "yaw"], "attitude [rad]")],
                          both, f"{plan.scenario.name}: torso (green: both hands hold)", out_dir / "torso.png"))

    fig, axs = plt.subplots(2, 2, figsize=(12, 7), sharex=True)
    for col, h in enumerate(HANDS):
        _lines(axs[0, col], t, S[f"p_{h}"], [f"p_{a}" for a in _AXES], f"{h} hand position [m]")
        _lines(axs[1, col], t, S[f"f_{h}"], [f"f_{a}" for a in _AXES], f"{h} contact force [N]")
        for r in range(2):
            _bands(axs[r, col], t, S[f"contact_{h}"])
            axs[r, col].legend(loc="best", fontsize=8)
        axs[1, col].set_xlabel("t [s]")
    fig.suptitle(f"{plan.scenario.name}: hands (blue bands: grasping)")
    paths.append(_save(fig, out_dir / "hands.png"))

    alpha = np.gradient(S["rpy_rate"], t, axis=0)
    paths.append(_stacked(t, [(S["a"], [f"a_{a}" for a in _AXES], "CoM acceleration [m/s^2]"),
                              (alpha, ["roll", "pitch", "yaw"], "Euler acceleration [rad/s^2]")],
                          both, f"{plan.scenario.name}: accelerations (Eq. 6)", out_dir / "accelerations.png"))

    fig, ax = plt.subplots(figsize=(8, 5))
    for i, rail in enumerate(plan.scenario.handrails):
        ax.plot([rail.start[0], rail.end[0]], [rail.start[1], rail.end[1]], color="0.5", lw=4, alpha=0.6)
        ax.text(rail.start[0], rail.start[1] + 0.02, f"rail {i}", fontsize=8, color="0.4")
    ax.plot(S["r"][:, 0], S["r"][:, 1], "k-", label="CoM")
    for h, c in zip(HANDS, ("tab:orange", "tab:purple")):
        ax.plot(S[f"p_{h}"][:, 0], S[f"p_{h}"][:, 1], "-", color=c, alpha=0.6, label=f"{h} hand")
        pts = plan.grasp_points_W[h]
        ax.plot(pts[:, 0], pts[:, 1], "o", color=c)
        for j, p in enumerate(pts):
            ax.annotate(str(j), p[:2], textcoords="offset points", xytext=(3, 3), fontsize=8, color=c)
    ax.set_aspect("equal")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.legend(fontsize=8)
    ax.set_title(f"{plan.scenario.name}: top view, grasp points numbered")
    paths.append(_save(fig, out_dir / "top_view.png"))
    return paths
