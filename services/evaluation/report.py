"""What `lejon eval` prints: the 2006 report's tables (chapter 4.2), the JSON document, the README table.

The 2006 report set out, per figure and size, one line per power level: M, the measured (here the true) end
pose, beside B, the pose the drive computed (here the odometric one). We keep that layout, one line
per controller and power level, and add the three errors of `services.evaluation.run` (truth,
odometry, control: position cm and heading °) and the figure's time and correction moves. Pure:
strings and dicts from rows, no I/O.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence

from schemas.common import Pose
from services.evaluation.run import CONTROLLERS, CURVE_RADIUS_CM, FIGURES, Row, summary

HEADER = (
    f"{'controller':<10} {'P':>2} | {'M x':>7} {'M y':>7} {'M θ':>7} | {'B x':>7} {'B y':>7} {'B θ':>7} | "
    f"{'truth cm':>8} {'°':>6} | {'odometry cm':>11} {'°':>6} | {'control cm':>10} {'°':>6} | "
    f"{'time s':>6} {'moves':>5}"
)
"""The column heads of a figure's table: M the mean true end pose, B the mean odometric end pose
(x, y in cm, θ in degrees), the three errors (position cm, heading °), time and correction moves."""

SUMMARY_HEADER = (
    f"{'controller':<10} {'figure':<9} {'cells':>5} | {'truth cm':>8} {'°':>6} {'along cm':>8} | "
    f"{'odometry cm':>11} {'°':>6} | {'control cm':>10} {'°':>6} | {'time s':>6} {'moves':>5}"
)


def figure_label(figure: str, size: float) -> str:
    """The figure as the 2006 report names it: TRANSLATE 100 cm, ROTATE 90°, CURVE R = 50 cm, 90°."""
    if figure == "translate":
        return f"TRANSLATE {size:g} cm"
    if figure == "rotate":
        return f"ROTATE {size:g}°"
    if figure == "curve":
        return f"CURVE R = {CURVE_RADIUS_CM:g} cm, {size:g}°"
    return "COURSE (the demo's closed course)"


def _pose(p: Pose) -> str:
    return f"{p.x_cm:7.1f} {p.y_cm:7.1f} {p.theta_deg:7.1f}"


def row_line(r: Row) -> str:
    """One power level of one controller: M | B, the three errors, time and correction moves."""
    t, o, c = r.truth_error, r.odometry_error, r.control_error
    return (
        f"{r.controller:<10} {r.power:>2} | {_pose(r.truth)} | {_pose(r.odometry)} | "
        f"{t.position_cm:8.2f} {t.heading_deg:6.2f} | {o.position_cm:11.2f} {o.heading_deg:6.2f} | "
        f"{c.position_cm:10.2f} {c.heading_deg:6.2f} | {r.time_s:6.1f} {r.corrections:5.2f}"
    )


def _order(rows: Sequence[Row]) -> list[Row]:
    def key(r: Row) -> tuple[int, float, int, int]:
        figure = FIGURES.index(r.figure) if r.figure in FIGURES else len(FIGURES)
        controller = CONTROLLERS.index(r.controller) if r.controller in CONTROLLERS else len(CONTROLLERS)
        return figure, r.size, controller, r.power

    return sorted(rows, key=key)


def tables(rows: Sequence[Row]) -> list[str]:
    """The 2006 report's layout: a table per figure and size, one line per controller and power level."""
    lines: list[str] = []
    ordered = _order(rows)
    groups: list[list[Row]] = []
    for r in ordered:
        if groups and (groups[-1][0].figure, groups[-1][0].size) == (r.figure, r.size):
            groups[-1].append(r)
        else:
            groups.append([r])
    for group in groups:
        first = group[0]
        target = first.target
        lines += [
            f"{figure_label(first.figure, first.size)} — target x {target.x_cm:.1f} cm, "
            f"y {target.y_cm:.1f} cm, θ {target.theta_deg:.1f}°; {first.runs} runs per line",
            HEADER,
            *(row_line(r) for r in group),
            "",
        ]
    return lines


def summary_lines(rows: Sequence[Row]) -> list[str]:
    """The headline per controller and figure type: the means over its cells."""
    lines = ["summary: means over the cells (every size and power level) of each figure", SUMMARY_HEADER]
    for s in summary(rows):
        lines.append(
            f"{s['controller']!s:<10} {s['figure']!s:<9} {s['cells']:>5} | "
            f"{s['truth_position_cm']:8.2f} {s['truth_heading_deg']:6.2f} {s['truth_along_cm']:8.2f} | "
            f"{s['odometry_position_cm']:11.2f} {s['odometry_heading_deg']:6.2f} | "
            f"{s['control_position_cm']:10.2f} {s['control_heading_deg']:6.2f} | "
            f"{s['time_s']:6.1f} {s['corrections']:5.2f}"
        )
    return lines


def text(rows: Sequence[Row], seconds: float) -> str:
    """The whole text output of `lejon eval`."""
    return "\n".join([*tables(rows), *summary_lines(rows), "", f"evaluated in {seconds:.2f} s"]) + "\n"


def document(
    rows: Sequence[Row], *, profile: str, runs: int, seed: int, correct: bool, seconds: float
) -> dict[str, object]:
    """The `--json` object: every row as `Row.as_dict()`, the summary and the run's settings."""
    return {
        "profile": profile,
        "runs": runs,
        "seed": seed,
        "correct": correct,
        "seconds": seconds,
        "rows": [r.as_dict() for r in rows],
        "summary": summary(rows),
    }


_METRICS: tuple[tuple[str, Callable[[Row], float], Callable[[Row], float] | None], ...] = (
    ("position cm", lambda r: r.truth_error.position_cm, lambda r: r.odometry_error.position_cm),
    ("along cm", lambda r: r.truth_error.along_cm, lambda r: r.odometry_error.along_cm),
    ("heading °", lambda r: r.truth_error.heading_deg, lambda r: r.odometry_error.heading_deg),
    ("time s", lambda r: r.time_s, None),
)


def _mean(values: Sequence[float]) -> float:
    return sum(values) / len(values) if values else math.nan


def _cell(value: float) -> str:
    return "–" if math.isnan(value) else f"{value:.2f}"


def markdown(rows: Sequence[Row], command: str, ours: str = "lejon", baseline: str = "lejon2006") -> str:
    """The README's table: per figure the mean truth errors of every controller side by side, the
    baseline's over ours (how many times closer ours ends), and the odometry floor under ours (the
    true against the odometric end pose of the same runs: what no sensor-steered controller sees)."""
    present: list[str] = [c for c in CONTROLLERS if any(r.controller == c for r in rows)]
    ratio = ours in present and baseline in present
    head = ["figure", "truth error", *(f"`{c}`" for c in present)]
    if ratio:
        head.append(f"`{baseline}` / `{ours}`")
    head.append(f"odometry floor (`{ours}`)" if ours in present else "odometry floor")
    lines = [
        f"`{command}` — means over every size and power level of each figure; truth error: true end "
        "pose against the commanded one.",
        "",
        "| " + " | ".join(head) + " |",
        "|" + " --- |" * len(head),
    ]
    for figure in [f for f in FIGURES if any(r.figure == f for r in rows)]:
        for label, truth, floor in _METRICS:
            means = {
                c: _mean([truth(r) for r in rows if r.figure == figure and r.controller == c])
                for c in present
            }
            cells = [figure, label, *(_cell(means[c]) for c in present)]
            if ratio:
                cells.append(_cell(means[baseline] / means[ours]) if means[ours] > 0 else "–")
            under = [r for r in rows if r.figure == figure and (r.controller == ours or ours not in present)]
            cells.append(_cell(_mean([floor(r) for r in under])) if floor else "")
            lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"
