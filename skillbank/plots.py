"""Small figures for the UI and the reports (PNG bytes, matplotlib's Agg backend)."""

from __future__ import annotations

import base64
import io
from collections.abc import Sequence
from typing import TYPE_CHECKING

import numpy as np
import pandas as pd

if TYPE_CHECKING:
    from skillbank.learning.recognition import RecognizedSegment


def _pyplot():
    """pyplot on the Agg backend, drawing every text as it is: skill names and recording ids
    are data, and a ``$`` in one must not be read as mathtext (which can fail to parse)."""
    import matplotlib

    matplotlib.use("Agg")
    matplotlib.rcParams["text.parse_math"] = False
    import matplotlib.pyplot as plt

    return plt


def _png(fig, laid_out: bool = False) -> bytes:
    """The figure as PNG; ``laid_out``: its layout is set already (``tight_layout``), so it is
    drawn once, not measured first (``bbox_inches="tight"`` draws it twice: per recording, that
    is most of a proposal's time)."""
    buffer = io.BytesIO()
    fig.savefig(buffer, format="png", dpi=72, bbox_inches=None if laid_out else "tight")
    return buffer.getvalue()


def augmentation_figure(library: pd.DataFrame, training: pd.DataFrame, skills: int = 4, per_skill: int = 5) -> bytes:
    """For a few skills: the template (black) and some of its augmentations, x and y
    over the samples and the path seen from above."""
    plt = _pyplot()

    shown = library.drop_duplicates("skill").head(skills)
    fig, axes = plt.subplots(2, max(1, len(shown)), figsize=(3.2 * max(1, len(shown)), 5.4), squeeze=False)
    for col, (_, template) in enumerate(shown.iterrows()):
        augmented = training[training["template_id"] == template["template_id"]].head(per_skill)
        top, bottom = axes[0, col], axes[1, col]
        for _, row in augmented.iterrows():
            top.plot(row["x"], lw=0.8, alpha=0.7)
            bottom.plot(row["y"], row["x"], lw=0.8, alpha=0.7)
        top.plot(template["x"], "k", lw=1.6)
        bottom.plot(template["y"], template["x"], "k", lw=1.6)
        top.set_title(template["skill"], fontsize=9)
        top.set_xlabel("sample", fontsize=8)
        top.set_ylabel("x [m]", fontsize=8)
        bottom.set_xlabel("y [m]", fontsize=8)
        bottom.set_ylabel("x [m]", fontsize=8)
        bottom.invert_xaxis()  # seen from above, facing the robot: +y to the left
        bottom.set_aspect("equal", adjustable="datalim")
    fig.tight_layout()
    png = _png(fig)
    plt.close(fig)
    return png


def sfd_figure(n_active: np.ndarray, accuracy: np.ndarray, selected: int) -> bytes:
    """Validation accuracy as features are detached (log scale), the chosen step marked."""
    plt = _pyplot()

    fig, ax = plt.subplots(figsize=(5.0, 3.2))
    ax.plot(n_active, accuracy, "-", lw=1.2)
    ax.plot(
        n_active[selected],
        accuracy[selected],
        "o",
        color="crimson",
        label=f"kept {int(n_active[selected])} of {int(n_active[0])} features",
    )
    ax.set_xscale("log")
    ax.invert_xaxis()  # detachment proceeds to the right
    ax.set_xlabel("active features")
    ax.set_ylabel("validation accuracy")
    ax.legend(fontsize=8, loc="lower left")
    ax.grid(alpha=0.3)
    fig.tight_layout()
    png = _png(fig)
    plt.close(fig)
    return png


def confusion_figure(truth, predicted, title: str) -> bytes:
    """Confusion matrix (rows: true skill, columns: predicted), counts in the cells."""
    plt = _pyplot()

    labels = sorted(set(truth) | set(predicted))
    index = {label: i for i, label in enumerate(labels)}
    counts = np.zeros((len(labels), len(labels)), dtype=int)
    for t, p in zip(truth, predicted):
        counts[index[t], index[p]] += 1
    size = 1.0 + 0.45 * len(labels)
    fig, ax = plt.subplots(figsize=(size + 1.5, size))
    ax.imshow(counts, cmap="Blues")
    for i in range(len(labels)):
        for j in range(len(labels)):
            if counts[i, j]:
                ax.text(
                    j,
                    i,
                    counts[i, j],
                    ha="center",
                    va="center",
                    fontsize=7,
                    color="white" if counts[i, j] > counts.max() / 2 else "black",
                )
    ax.set_xticks(range(len(labels)), labels, rotation=60, ha="right", fontsize=7)
    ax.set_yticks(range(len(labels)), labels, fontsize=7)
    ax.set_xlabel("predicted")
    ax.set_ylabel("true skill")
    ax.set_title(title, fontsize=9)
    fig.tight_layout()
    png = _png(fig)
    plt.close(fig)
    return png


def segmentation_figure(
    t: np.ndarray, xyz: np.ndarray, change_points_s: Sequence[float], segments: Sequence[RecognizedSegment], title: str
) -> bytes:
    """TCP position over time (x, y, z in mm about their means), the change points as dashed
    lines, each segment's recognised skill above it (red when flagged new)."""
    plt = _pyplot()

    fig, ax = plt.subplots(figsize=(7.5, 3.0))
    centred = 1000.0 * (np.asarray(xyz) - np.mean(xyz, axis=0))
    for i, name in enumerate("xyz"):
        ax.plot(t, centred[:, i], lw=1.1, label=name)
    for c in change_points_s:
        ax.axvline(c, color="black", ls="--", lw=1.0)
    top = ax.get_ylim()[1]
    for s in segments:
        ax.text(
            (s.start_s + s.end_s) / 2,
            top,
            s.classification.skill + (" (new?)" if s.classification.novel else ""),
            ha="center",
            va="bottom",
            fontsize=8,
            color="crimson" if s.classification.novel else "black",
        )
    ax.set_xlabel("time [s]")
    ax.set_ylabel("TCP position - mean [mm]")
    ax.set_title(title, fontsize=9, pad=14)
    ax.legend(fontsize=7, loc="lower right", ncol=3)
    ax.grid(alpha=0.3)
    fig.tight_layout()
    png = _png(fig, laid_out=True)
    plt.close(fig)
    return png


def execution_figure(demonstrated: np.ndarray, planned: np.ndarray, executed: np.ndarray, title: str) -> bytes:
    """A task program's executed TCP path over the demonstrated one and the plan, (n, 3) m
    each in the base frame: seen from above (y against x, as facing the robot) and from the
    side (z against x), in mm."""
    plt = _pyplot()

    fig, (top, side) = plt.subplots(1, 2, figsize=(7.5, 3.2))
    paths = (
        (demonstrated, "demonstrated", {"color": "0.55", "lw": 2.4}),
        (planned, "planned", {"color": "tab:blue", "lw": 1.0, "ls": "--"}),
        (executed, "executed", {"color": "crimson", "lw": 1.0}),
    )
    for xyz, label, style in paths:
        mm = 1000.0 * np.asarray(xyz)
        top.plot(mm[:, 1], mm[:, 0], label=label, **style)
        side.plot(mm[:, 0], mm[:, 2], label=label, **style)
    top.plot(1000.0 * demonstrated[0, 1], 1000.0 * demonstrated[0, 0], "o", ms=4, color="black")  # where it starts
    top.invert_xaxis()
    top.set_aspect("equal", adjustable="datalim")
    top.set_xlabel("y [mm]")
    top.set_ylabel("x [mm]")
    top.set_title("from above", fontsize=8)
    side.set_aspect("equal", adjustable="datalim")
    side.set_xlabel("x [mm]")
    side.set_ylabel("z [mm]")
    side.set_title("from the side", fontsize=8)
    for ax in (top, side):
        ax.grid(alpha=0.3)
    side.legend(fontsize=7, loc="best")
    fig.suptitle(title, fontsize=9)
    fig.tight_layout()
    png = _png(fig, laid_out=True)
    plt.close(fig)
    return png


def template_figure(series: np.ndarray, skill: str) -> bytes:
    """A template (length, 3) seen from above (y against x, as facing the robot) and from
    the side (z over the samples): small, to compare a segment against."""
    plt = _pyplot()

    fig, (top, side) = plt.subplots(1, 2, figsize=(3.2, 1.6), gridspec_kw={"width_ratios": [1, 1.3]})
    top.plot(series[:, 1], series[:, 0], lw=1.4)
    top.plot(series[0, 1], series[0, 0], "o", ms=3, color="crimson")  # where it starts
    top.invert_xaxis()
    top.set_aspect("equal", adjustable="datalim")
    side.plot(series[:, 2], lw=1.2, color="tab:green")
    mid = float(np.mean(series[:, 2]))  # at least +-2 cm shown: a flat skill looks flat
    side.set_ylim(min(series[:, 2].min(), mid - 0.02), max(series[:, 2].max(), mid + 0.02))
    for ax in (top, side):
        ax.set_xticks([])
        ax.set_yticks([])
    top.set_title(skill, fontsize=8)
    side.set_title("z over time", fontsize=7)
    fig.tight_layout()
    png = _png(fig)
    plt.close(fig)
    return png


def learning_curve_figure(curve: pd.DataFrame) -> bytes:
    """Held-out accuracy against answers, one line per ordering of the queue (the report
    ``loop_learning_curve``) with its bootstrap interval shaded; a round whose candidate the
    gate refused is a hollow marker."""
    plt = _pyplot()

    fig, ax = plt.subplots(figsize=(5.6, 3.4))
    for ordering, mine in curve.groupby("ordering", sort=True):
        mine = mine.sort_values("round")
        (line,) = ax.plot(mine["answers"], mine["accuracy"], "-o", lw=1.4, ms=4, label=str(ordering))
        ax.fill_between(
            mine["answers"], mine["accuracy_ci_low"], mine["accuracy_ci_high"], color=line.get_color(), alpha=0.12
        )
        refused = mine[(mine["gate_reason"] != "") & ~mine["promoted"]]
        ax.plot(refused["answers"], refused["accuracy"], "o", ms=7, mfc="white", color=line.get_color())
    ax.set_xlabel("answers (recordings reviewed)")
    ax.set_ylabel("held-out single-skill accuracy")
    ax.set_ylim(-0.02, 1.02)
    ax.grid(alpha=0.3)
    ax.legend(title="queue order", fontsize=8, loc="lower right")
    fig.tight_layout()
    png = _png(fig)
    plt.close(fig)
    return png


def markdown_image(png: bytes, alt: str) -> str:
    return f"![{alt}](data:image/png;base64,{base64.b64encode(png).decode()})"


def finite_series(table: pd.DataFrame, channels=("x", "y", "z")) -> bool:
    return all(np.isfinite(np.asarray(v, dtype=float)).all() for c in channels for v in table[c])
