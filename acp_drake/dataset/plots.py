"""Figures of one labelled episode, like the paper's Fig. 4 and 5: the stiffness along the
world axes over time, the reference and virtual-target trajectories in 3-D with the compliant
direction, and the wrench. Matplotlib figures without pyplot (no global state), saved as PNG
by the Agg renderer.
"""

from __future__ import annotations

import io
from collections.abc import Sequence
from pathlib import Path

import numpy as np
from matplotlib import colormaps
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from acp_drake.cli import write_atomically
from acp_drake.control.compliance import stiffness_matrix
from acp_drake.dataset import layout
from acp_drake.dataset.streams import Episode
from acp_drake.learning.labels import LabelConfig, centred_moving_average

AXES = ("x", "y", "z")
COLOURS = ("tab:red", "tab:green", "tab:blue")
ARROW_PERIOD = 0.1  # the compliant direction is drawn every this many seconds [s]
ARROW_LENGTH = 0.03  # ... this long at k_min [m]


def _title(episode: Episode, name: str) -> str:
    a = episode.attrs
    outcome = "success" if a.get("success") else f"failure: {a['metrics'].get('failure')}"
    return f"{name}: {a['task']} / {a['scenario']}, seed {a['seed']} ({outcome})"


def _arm_name(episode: Episode, i: int) -> str:
    names = episode.attrs.get("arm_names") or []
    return f"arm {i} ({names[i]})" if i < len(names) else f"arm {i}"


def _save(fig: Figure, path: Path) -> Path:
    FigureCanvasAgg(fig)
    buffer = io.BytesIO()
    fig.savefig(buffer, format="png", dpi=110)
    write_atomically(path, buffer.getvalue())
    return path


def stiffness_figure(episode: Episode, labels: list[dict], configs: Sequence[LabelConfig],
                     name: str) -> Figure:
    """Per arm: the scalar label k and the labelled stiffness K = S diag(k, k_max, k_max) S^T
    (compliant along f, the direction from the pose to the virtual target) along each world
    axis (e_i^T K e_i), over time. (The decoder at run time also needs that offset to exceed
    1 mm before it trusts the direction.)"""
    n = len(episode.arms)
    fig = Figure(figsize=(9, 2.8 * n + 0.6), layout="constrained")
    axes = fig.subplots(n, 1, squeeze=False)[:, 0]
    for i, (arm, lab, ax, config) in enumerate(zip(episode.arms, labels, axes, configs,
                                                   strict=True)):
        d = lab[layout.VIRTUAL_TARGET][:, :3] - arm.pose[:, :3]
        K = stiffness_matrix(d, lab[layout.STIFFNESS], k_high=config.k_max,
                             min_direction=1e-12)
        for j in range(3):
            ax.plot(arm.time, K[:, j, j], color=COLOURS[j], label=f"K{AXES[j]}{AXES[j]} (world)")
        ax.plot(arm.time, lab[layout.STIFFNESS], "k--", lw=1.0, label="k along f")
        ax.set_ylim(0.0, 1.08 * config.k_max)
        ax.set_ylabel("stiffness [N/m]")
        ax.set_title(_arm_name(episode, i), fontsize=10)
        ax.legend(loc="best", fontsize=8, ncol=2)
        ax.grid(alpha=0.3)
    axes[-1].set_xlabel("time [s]")
    fig.suptitle(_title(episode, name), fontsize=11)
    return fig


def trajectory_figure(episode: Episode, labels: list[dict], configs: Sequence[LabelConfig],
                      name: str) -> Figure:
    """Per arm, in 3-D: the reference (measured) and virtual-target paths, and every
    ARROW_PERIOD the compliant direction (towards the virtual target), drawn ARROW_LENGTH
    long at k_min and shorter as k rises to k_max (the true offset f / k is only millimetres)."""
    n = len(episode.arms)
    fig = Figure(figsize=(6.0 * n, 5.8), layout="constrained")
    cmap = colormaps["viridis"]
    for i, (arm, lab, config) in enumerate(zip(episode.arms, labels, configs, strict=True)):
        ax = fig.add_subplot(1, n, i + 1, projection="3d")
        p, v, k = arm.pose[:, :3], lab[layout.VIRTUAL_TARGET][:, :3], lab[layout.STIFFNESS]
        ax.plot(*p.T, color="tab:blue", lw=1.2, label="reference (measured)")
        ax.plot(*v.T, color="tab:orange", lw=1.0, label="virtual target")
        step = max(1, round(ARROW_PERIOD / np.median(np.diff(arm.time))))
        span = config.k_max - config.k_min
        for s in range(0, len(p), step):
            d = v[s] - p[s]
            if np.linalg.norm(d) > 0.0 and k[s] < config.k_max:
                softness = (config.k_max - k[s]) / span if span > 0 else 1.0
                tip = p[s] + ARROW_LENGTH * softness * d / np.linalg.norm(d)
                ax.plot(*np.stack([p[s], tip]).T, color=cmap(softness), lw=1.6)
        ax.scatter(*p[0], color="k", s=12, label="start")
        both = np.concatenate([p, v])
        centre = 0.5 * (both.min(axis=0) + both.max(axis=0))
        extent = np.ptp(both, axis=0)
        extent = np.maximum(extent, 0.3 * max(float(extent.max()), 0.01))
        for set_lim, c, e in zip((ax.set_xlim, ax.set_ylim, ax.set_zlim), centre, extent,
                                 strict=True):
            set_lim(c - 0.55 * e, c + 0.55 * e)
        ax.set_box_aspect(tuple(extent))
        ax.set_xlabel("x [m]")
        ax.set_ylabel("y [m]")
        ax.set_zlabel("z [m]")
        ax.set_title(f"{_arm_name(episode, i)}: compliant direction (yellow: k = "
                     f"{config.k_min:g}, purple: stiffer), k {k.min():.0f}-{k.max():.0f} N/m",
                     fontsize=9)
        ax.legend(loc="upper left", fontsize=8)
    fig.suptitle(_title(episode, name), fontsize=11)
    return fig


def wrench_figure(episode: Episode, configs: Sequence[LabelConfig], name: str) -> Figure:
    """Per arm: the compensated tool-frame force and torque at the sensor rate, their centred
    moving average (what the labels use), |f| against f_min and f_max, and the teacher's hand
    force for reference."""
    n = len(episode.arms)
    fig = Figure(figsize=(10, 2.6 * 3 * n / 1.5), layout="constrained")
    axes = fig.subplots(3 * n, 1, sharex=True, squeeze=False)[:, 0]
    for i, (arm, config) in enumerate(zip(episode.arms, configs, strict=True)):
        filtered = centred_moving_average(arm.wrench, arm.wrench_time, config.window_s,
                                          edges=config.edges)
        ax_f, ax_t, ax_m = axes[3 * i: 3 * i + 3]
        for j in range(3):
            ax_f.plot(arm.wrench_time, arm.wrench[:, j], color=COLOURS[j], lw=0.4, alpha=0.35)
            ax_f.plot(arm.wrench_time, filtered[:, j], color=COLOURS[j], lw=1.4,
                      label=f"f{AXES[j]}")
            ax_t.plot(arm.wrench_time, arm.wrench[:, 3 + j], color=COLOURS[j], lw=0.4,
                      alpha=0.35)
            ax_t.plot(arm.wrench_time, filtered[:, 3 + j], color=COLOURS[j], lw=1.4,
                      label=f"τ{AXES[j]}")
        ax_f.set_ylabel("force [N]\n(tool frame)")
        ax_t.set_ylabel("torque [N m]")
        ax_f.set_title(f"{_arm_name(episode, i)}: compensated wrench (thin: "
                       f"{episode.attrs['wrench_rate_hz']:.0f} Hz, thick: "
                       f"{config.window_s:g} s centred average)", fontsize=9)
        ax_m.plot(arm.wrench_time, np.linalg.norm(filtered[:, :3], axis=1), "k", lw=1.4,
                  label="|f| filtered")
        ax_m.plot(arm.time, np.linalg.norm(arm.hand_wrench[:, :3], axis=1), color="tab:purple",
                  lw=0.8, ls=":", label="teacher's hand |force| (not a policy input)")
        for level, text in ((config.f_min, "f_min"), (config.f_max, "f_max")):
            ax_m.axhline(level, color="grey", lw=0.8, ls="--")
            ax_m.text(arm.time[0], level, f" {text}", fontsize=7, va="bottom", color="grey")
        ax_m.set_ylabel("|force| [N]")
        for ax in (ax_f, ax_t, ax_m):
            ax.grid(alpha=0.3)
            ax.legend(loc="upper right", fontsize=7, ncol=3)
    axes[-1].set_xlabel("time [s]")
    fig.suptitle(_title(episode, name), fontsize=11)
    return fig


def plot_episode(episode: Episode, labels: list[dict], configs: Sequence[LabelConfig],
                 name: str, out: Path) -> list[Path]:
    """Write the three figures of episode `name` into the folder `out` (`configs`: each arm's
    label settings); return their paths."""
    out = Path(out)
    return [
        _save(stiffness_figure(episode, labels, configs, name), out / f"{name}_stiffness.png"),
        _save(trajectory_figure(episode, labels, configs, name),
              out / f"{name}_trajectory.png"),
        _save(wrench_figure(episode, configs, name), out / f"{name}_wrench.png"),
    ]
