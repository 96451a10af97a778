"""The stiffness plot of a policy rollout: per arm, the commanded stiffness along each world
axis and the compliant direction's k, over the contact force. Matplotlib without pyplot (no
global state), saved as PNG by the Agg renderer."""

from __future__ import annotations

import io
from pathlib import Path

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from acp_drake.cli import write_atomically

AXES = ("x", "y", "z")
COLOURS = ("tab:red", "tab:green", "tab:blue")


def rollout_figure(times: np.ndarray, stiffness: list[np.ndarray], force: list[np.ndarray],
                   arm_names: list[str], title: str) -> Figure:
    """`stiffness[i]`: (T, 9) row-major world stiffness of arm i as the admittance controller
    received it; `force[i]`: (T, 3) compensated contact force in world [N]."""
    n = len(arm_names)
    fig = Figure(figsize=(9, 3.0 * n + 0.6), layout="constrained")
    axes = fig.subplots(n, 1, squeeze=False)[:, 0]
    for name, K_flat, f, ax in zip(arm_names, stiffness, force, axes, strict=True):
        K = K_flat.reshape(-1, 3, 3)
        for j, (axis, colour) in enumerate(zip(AXES, COLOURS, strict=True)):
            ax.plot(times, K[:, j, j], color=colour, label=f"K along world {axis}")
        ax.plot(times, np.linalg.eigvalsh(K)[:, 0], "k--", lw=1.0,
                label="k (softest direction)")
        ax.set_ylabel("stiffness [N/m]")
        ax.set_ylim(0.0, 1.1 * max(float(np.max(K[:, range(3), range(3)])), 1.0))
        ax.set_title(name)
        ax.legend(loc="upper left", fontsize=7)
        twin = ax.twinx()
        twin.plot(times, np.linalg.norm(f, axis=1), color="tab:gray", alpha=0.7, lw=1.0)
        twin.set_ylabel("|contact force| [N]", color="tab:gray")
    axes[-1].set_xlabel("time [s]")
    fig.suptitle(title)
    return fig


def save_rollout_plot(path: Path, *args, **kwargs) -> Path:
    """rollout_figure(...) written atomically as a PNG at `path`."""
    fig = rollout_figure(*args, **kwargs)
    FigureCanvasAgg(fig)
    buffer = io.BytesIO()
    fig.savefig(buffer, format="png", dpi=110)
    write_atomically(path, buffer.getvalue())
    return path
