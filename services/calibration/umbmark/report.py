"""What `lejon umbmark` prints and writes: the table of return errors and the estimate, the JSON
document (read back for `--compare`), and the plot of the return positions."""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

from lejon_bus.errors import InvalidInput
from schemas.common import Pose
from schemas.profile import DriveParameters
from services.calibration.umbmark.core import (
    Method,
    Run,
    Umbmark,
    corrected_geometry,
    estimate,
    exact_geometry,
)


def report(result: Umbmark, profile: DriveParameters, method: Method = "exact") -> list[str]:
    """The return errors, the centres of gravity and what the formulas and the exact fit make of
    them; the correction is the `method`'s."""
    lines = ["| direction | run | ε x (cm) | ε y (cm) |", "| --- | --- | --- | --- |"]
    for direction, points in (("cw", result.cw), ("ccw", result.ccw)):
        lines += [f"| {direction} | {k + 1} | {x:.2f} | {y:.2f} |" for k, (x, y) in enumerate(points)]
    cw, ccw = result.cg_cw, result.cg_ccw
    geometry = corrected_geometry(profile, result, method)
    e_d, e_b = estimate(result, method)
    if result.turn_cw or result.turn_ccw:
        lines += ["", "| direction | turn run | ε θ (°) |", "| --- | --- | --- |"]
        for direction, values in (("cw", result.turn_cw), ("ccw", result.turn_ccw)):
            lines += [f"| {direction} | {k + 1} | {v:.2f} |" for k, v in enumerate(values)]
    lines += [
        "",
        f"centre of gravity: cw ({cw[0]:.2f}, {cw[1]:.2f}) cm, ccw ({ccw[0]:.2f}, {ccw[1]:.2f}) cm",
        f"E_max,syst = {result.e_max_syst_cm:.2f} cm",
        f"formulas: α = {math.degrees(result.alpha_rad):.3f}° per turn, "
        f"β = {math.degrees(result.beta_rad):.3f}° per leg, E_d = {result.e_d:.5f}, E_b = {result.e_b:.5f}",
    ]
    if method == "exact":
        fit = exact_geometry(result)
        spread = f"squares {fit.scatter_cm:.2f} cm rms"
        if math.isfinite(fit.square_theta_scatter_deg):
            spread += f", {fit.square_theta_scatter_deg:.2f}° rms"
        if math.isfinite(fit.turn_scatter_deg):
            spread += f"; turns {fit.turn_scatter_deg:.2f}° rms"
        lines.append(
            f"exact fit: E_d = {fit.e_d:.5f} ± {fit.e_d_sd:.5f}, E_b = {fit.e_b:.5f} ± {fit.e_b_sd:.5f} "
            f"(standard errors from the runs' scatter about the fit: {spread})"
        )
    lines += [
        f"E_d = D_R/D_L = {e_d:.5f}, E_b = {e_b:.5f} ({method})",
        "corrected: " + ", ".join(f"{k} = {v:.4f}" for k, v in geometry.items()),
    ]
    return lines


def as_json(result: Umbmark, method: Method = "exact") -> dict[str, Any]:
    """The runs (return errors; each run's odometric figures as [x, y, θ]) and the estimate."""
    e_d, e_b = estimate(result, method)

    def runs(figures: tuple[Run, ...]) -> list[list[list[float]]]:
        return [[[p.x_cm, p.y_cm, p.theta_deg] for p in run] for run in figures]

    return {
        "side_cm": result.side_cm,
        "axle_cm": result.axle_cm,
        "cw": [list(p) for p in result.cw],
        "ccw": [list(p) for p in result.ccw],
        "cw_figures": runs(result.cw_figures),
        "ccw_figures": runs(result.ccw_figures),
        "cw_theta": list(result.cw_theta),
        "ccw_theta": list(result.ccw_theta),
        "turn_cw": list(result.turn_cw),
        "turn_ccw": list(result.turn_ccw),
        "turn_cw_figures": runs(result.turn_cw_figures),
        "turn_ccw_figures": runs(result.turn_ccw_figures),
        "e_max_syst_cm": result.e_max_syst_cm,
        "method": method,
        "e_d": e_d,
        "e_b": e_b,
    }


def from_json(path: Path) -> Umbmark:
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
        return Umbmark(
            float(data["side_cm"]),
            float(data["axle_cm"]),
            tuple((float(x), float(y)) for x, y in data["cw"]),
            tuple((float(x), float(y)) for x, y in data["ccw"]),
            tuple(tuple(Pose(*map(float, p)) for p in run) for run in data.get("cw_figures", [])),
            tuple(tuple(Pose(*map(float, p)) for p in run) for run in data.get("ccw_figures", [])),
            tuple(float(v) for v in data.get("cw_theta", [])),
            tuple(float(v) for v in data.get("ccw_theta", [])),
            tuple(float(v) for v in data.get("turn_cw", [])),
            tuple(float(v) for v in data.get("turn_ccw", [])),
            tuple(tuple(Pose(*map(float, p)) for p in run) for run in data.get("turn_cw_figures", [])),
            tuple(tuple(Pose(*map(float, p)) for p in run) for run in data.get("turn_ccw_figures", [])),
        )
    except (OSError, ValueError, KeyError, TypeError) as error:
        raise InvalidInput("compare", f"is not a readable `lejon umbmark --json` file ({error})") from None


def plot(
    result: Umbmark,
    out: Path,
    compare: Umbmark | None = None,
    labels: tuple[str, str] = ("earlier", "this run"),
) -> Path:
    """The return positions of both directions and their centres of gravity (matplotlib, Agg);
    `compare` (an earlier run, `labels[0]`) drawn faint under `result` (`labels[1]`)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.patches import Circle

    fig, ax = plt.subplots(figsize=(6.5, 6.0))
    runs = [(labels[0], compare, 0.35), (labels[1], result, 1.0)] if compare else [("", result, 1.0)]
    for label, r, alpha in runs:
        if r is None:
            continue
        for direction, points, colour in (("cw", r.cw, "tab:red"), ("ccw", r.ccw, "tab:blue")):
            name = f"{direction} {label}".strip()
            ax.scatter([p[0] for p in points], [p[1] for p in points], color=colour, alpha=alpha, label=name)
            cg = r.cg_cw if direction == "cw" else r.cg_ccw
            ax.scatter([cg[0]], [cg[1]], color=colour, alpha=alpha, marker="x", s=120)
        ax.add_patch(Circle((0, 0), r.e_max_syst_cm, fill=False, linestyle="--", alpha=alpha, color="grey"))
    ax.axhline(0, color="grey", lw=0.5)
    ax.axvline(0, color="grey", lw=0.5)
    ax.set_aspect("equal", adjustable="datalim")
    ax.set_xlabel("ε x (cm)")
    ax.set_ylabel("ε y (cm)")
    title = f"UMBmark {result.side_cm:g} cm: E_max,syst {result.e_max_syst_cm:.2f} cm"
    if compare is not None:
        title += f" ({labels[0]} {compare.e_max_syst_cm:.2f} cm)"
    ax.set_title(title + "\n× centre of gravity, dashed: E_max,syst")
    ax.legend(loc="best", fontsize="small")
    fig.tight_layout()
    fig.savefig(out, dpi=110)
    plt.close(fig)
    return out
