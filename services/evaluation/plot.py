"""`lejon eval --plot DIR`: the evaluation's PNGs (matplotlib, Agg, as `lejon demo` plots).

Per figure type two pictures: `errors-FIGURE.png`, the truth error (position and heading) against
the size, one line per controller with the spread of its runs as error bars and its odometry floor
dashed (where the line meets the floor, the controller wastes nothing the sensors could see); and
`tracks-FIGURE.png`, the true (solid) and odometric (dashed) tracks of a few runs per controller.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

from schemas.common import Pose
from services.evaluation.report import figure_label
from services.evaluation.run import CONTROLLERS, FIGURES, Evaluation, Row


def pooled(
    rows: Sequence[Row], mean: Callable[[Row], float], sd: Callable[[Row], float]
) -> tuple[float, float]:
    """The mean and the sd over all runs of `rows` (cells of equal runs): the sd inside the cells
    and the spread of the cells' means (here: of the power levels at one size) together."""
    means = [mean(r) for r in rows]
    m = sum(means) / len(means)
    inner = sum(sd(r) ** 2 for r in rows) / len(rows)
    between = sum((v - m) ** 2 for v in means) / len(means)
    return m, math.sqrt(inner + between)


def _series(rows: Sequence[Row], field: str, part: str) -> tuple[list[float], list[float], list[float]]:
    def get(name: str) -> Callable[[Row], float]:
        return lambda r: float(getattr(getattr(r, name), part))

    sizes = sorted({r.size for r in rows})
    out = [pooled([r for r in rows if r.size == s], get(field), get(f"{field}_sd")) for s in sizes]
    return sizes, [m for m, _ in out], [s for _, s in out]


def _errors_plot(plt: Any, rows: Sequence[Row], figure: str, out: Path) -> Path:
    fig, axes = plt.subplots(1, 2, figsize=(11.0, 4.5), dpi=100)
    try:
        for ax, part, unit in ((axes[0], "position_cm", "cm"), (axes[1], "heading_deg", "°")):
            for k, controller in enumerate(c for c in CONTROLLERS if any(r.controller == c for r in rows)):
                mine = [r for r in rows if r.controller == controller]
                color = f"C{k}"
                sizes, means, sds = _series(mine, "truth_error", part)
                ax.errorbar(sizes, means, yerr=sds, fmt="-o", color=color, capsize=3, label=controller)
                sizes, floor, _ = _series(mine, "odometry_error", part)
                ax.plot(sizes, floor, "--", color=color, lw=1.0, label=f"{controller}: odometry floor")
            ax.set_xlabel({"translate": "distance [cm]", "course": "(one course)"}.get(figure, "angle [°]"))
            ax.set_ylabel(f"|truth error| [{unit}]")
            ax.set_title(f"{figure}: {'position' if unit == 'cm' else 'heading'} (mean ± sd over runs)")
            ax.grid(True, alpha=0.3)
        axes[1].legend(loc="best", fontsize="small")
        fig.tight_layout()
        fig.savefig(out, format="png")
    finally:
        plt.close(fig)
    return out


def trimmed(truth: Sequence[Pose], odometry: Sequence[Pose]) -> tuple[list[Pose], list[Pose]]:
    """The tracks up to the robot's last move: a batch keeps stepping a robot whose path has
    ended until the last robot ends, and those samples are not part of its figure (the harness's
    odometric samples there compose the end pose twice)."""
    end = max((k for k in range(1, len(truth)) if truth[k] != truth[k - 1]), default=0)
    return list(truth[: end + 1]), list(odometry[: end + 1])


def _tracks_plot(plt: Any, evaluation: Evaluation, figure: str, out: Path) -> Path:
    keys = [k for k in evaluation.tracks if k[1] == figure]
    controllers = [c for c in CONTROLLERS if any(k[0] == c for k in keys)]
    fig, axes = plt.subplots(
        1, len(controllers), figsize=(5.0 * len(controllers), 5.0), dpi=100, squeeze=False
    )
    try:
        for ax, controller in zip(axes[0], controllers, strict=True):
            sizes = sorted(k[2] for k in keys if k[0] == controller)
            for j, size in enumerate(sizes):
                for n, run in enumerate(evaluation.tracks[(controller, figure, size)]):
                    truth, odometry = trimmed(*run)
                    label = figure_label(figure, size) if n == 0 else None
                    ax.plot(
                        [p.x_cm for p in truth],
                        [p.y_cm for p in truth],
                        "-",
                        color=f"C{j}",
                        lw=1.2,
                        label=label,
                    )
                    ax.plot(
                        [p.x_cm for p in odometry], [p.y_cm for p in odometry], "--", color=f"C{j}", lw=0.9
                    )
            track_axes(ax, f"{controller}: true (solid) vs odometric (dashed)")
        fig.tight_layout()
        fig.savefig(out, format="png")
    finally:
        plt.close(fig)
    return out


def write_plots(evaluation: Evaluation, directory: Path) -> list[Path]:
    """Every PNG of the evaluation into `directory` (made if missing); the paths written."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    directory.mkdir(parents=True, exist_ok=True)
    written: list[Path] = []
    for figure in FIGURES:
        rows = [r for r in evaluation.rows if r.figure == figure]
        if rows:
            written.append(_errors_plot(plt, rows, figure, directory / f"errors-{figure}.png"))
        if any(k[1] == figure for k in evaluation.tracks):
            written.append(_tracks_plot(plt, evaluation, figure, directory / f"tracks-{figure}.png"))
    return written


def track_axes(ax: Any, title: str) -> None:
    """A plane of tracks: equal scales in cm, the title, a light grid and the legend."""
    ax.set_aspect("equal", adjustable="datalim")
    ax.set_xlabel("x [cm]")
    ax.set_ylabel("y [cm]")
    ax.set_title(title)
    ax.grid(True, alpha=0.3)
    ax.legend(loc="best", fontsize="small")
