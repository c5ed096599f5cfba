"""The README's generated tables: each between `<!-- headline: NAME -->` and `<!-- end headline -->`.

Each table is written by the command that measures it, on fixed seeds, so the README's figures are
a run's, to the digit: `lejon eval --readme README.md` (the accuracy headline, `accuracy`),
`lejon demo --readme README.md` (the demo course's closure under both controllers, `demo`) and
`lejon calibrate --readme README.md` (the curve table 4.5 under both readings of the 2006
Steerer, `curves`). A test regenerates every block and fails on any difference. Figures are given
to two significant digits (ratios to two decimals). Pure: strings from results, no I/O but
`write`.
"""

from __future__ import annotations

import math
import re
from collections.abc import Callable, Sequence
from pathlib import Path

from lejon_bus.errors import InvalidInput
from schemas.common import Pose
from schemas.figures import Figure
from schemas.profile import ControllerName, DriveParameters
from services.calibration.calibrate import Calibration
from services.evaluation.run import CURVE_RADIUS_CM, Row

BEGIN = "<!-- headline: {name} -->"
END = "<!-- end headline -->"

OURS: ControllerName = "lejon"
BASELINE: ControllerName = "lejon2006"
HEADLINE_CONTROLLERS: tuple[ControllerName, ...] = (OURS, BASELINE)
HEADLINE_FIGURES = ("translate", "rotate", "curve", "course")
CURVE_PROFILES = ("didi", "didi2006")
"""The curve table sets today's reading of the 2006 Steerer beside the one closer to table 4.5."""
CURVE_ANGLES = (45.0, 180.0)


def sig(value: float) -> str:
    """Two significant digits, whole numbers from 10 on: 0.35, 4.4, 7.0, 42."""
    if math.isnan(value):
        return "–"
    if abs(value) >= 9.95:
        return f"{value:.0f}"
    return f"{value:#.2g}".rstrip(".")


def _minus(text: str) -> str:
    return text.replace("-", "−")


# -- the accuracy headline (`lejon eval`) -------------------------------------------------------------


def accuracy(rows: Sequence[Row], profile: str, runs: int) -> str:
    """The headline: `lejon` beside `lejon2006` and the sensors' floor (the odometry error under
    `lejon`'s runs), per figure, means over the power levels, and the targets."""
    present = {(r.controller, r.figure) for r in rows}
    missing = [f"{c} {f}" for c in HEADLINE_CONTROLLERS for f in HEADLINE_FIGURES if (c, f) not in present]
    if missing:
        raise InvalidInput(
            "readme",
            "the accuracy headline needs the controllers lejon and lejon2006 on every figure "
            f"(translate, rotate, curve, course), missing: {', '.join(missing)}",
        )
    powers = sorted({r.power for r in rows})

    def cells(
        figure: str, sizes: Sequence[float] | None, of: Callable[[Row], float], floor: Callable[[Row], float]
    ) -> list[list[float]]:
        """Per column (ours, the baseline, the floor), per size: the mean over the power levels."""
        chosen = sorted({r.size for r in rows if r.figure == figure}) if sizes is None else list(sizes)
        out = []
        for controller, metric in ((OURS, of), (BASELINE, of), (OURS, floor)):
            mine = [r for r in rows if (r.controller, r.figure) == (controller, figure)]
            out.append([_mean([metric(r) for r in mine if r.size == s]) for s in chosen])
        return out

    def listed(values: list[float], unit: str) -> str:
        return " / ".join(sig(v) for v in values) + unit

    def spread(values: list[float], unit: str) -> str:
        return f"{sig(min(values))}–{sig(max(values))}{unit}"

    def sizes_of(figure: str) -> list[float]:
        return sorted({r.size for r in rows if r.figure == figure})

    def truth(e: str) -> Callable[[Row], float]:
        return lambda r: getattr(r.truth_error, e)

    def floor(e: str) -> Callable[[Row], float]:
        return lambda r: getattr(r.odometry_error, e)

    def control(e: str) -> Callable[[Row], float]:
        return lambda r: getattr(r.control_error, e)

    translate = cells("translate", None, truth("along_cm"), floor("along_cm"))
    rotate = cells("rotate", None, truth("heading_deg"), floor("heading_deg"))
    curve = cells("curve", None, truth("heading_deg"), floor("heading_deg"))
    near = [s for s in sizes_of("curve") if s <= 90.0]
    curve_position = cells("curve", near, truth("position_cm"), floor("position_cm"))
    course_cm = cells("course", None, control("position_cm"), floor("position_cm"))
    course_deg = cells("course", None, control("heading_deg"), floor("heading_deg"))
    true_cm = cells("course", None, truth("position_cm"), floor("position_cm"))
    true_deg = cells("course", None, truth("heading_deg"), floor("heading_deg"))

    def label(figure: str, unit: str) -> str:
        return " / ".join(f"{s:g}" for s in sizes_of(figure)) + unit

    def rotate_label() -> str:
        sizes = sizes_of("rotate")
        return f"{min(sizes):g}–{max(sizes):g}°"

    ratio = max(r.time_s / _time(rows, r) for r in rows if r.controller == OURS)
    head = f"{profile.upper()}, noise on, P{powers[0]}–P{powers[-1]}, {runs} robots per cell"
    table = [
        (f"| {head} | `{OURS}` | `{BASELINE}` | the sensors' floor | target |"),
        "| --- | --- | --- | --- | --- |",
        f"| TRANSLATE {label('translate', ' cm')}, mean \\|along-track error\\| | "
        + " | ".join(listed(c, " cm") for c in translate)
        + " | ≤ 1.0 cm |",
        f"| ROTATE {rotate_label()}, mean \\|heading error\\| | "
        + " | ".join(spread(c, "°") for c in rotate)
        + " | ≤ 5° |",
        f"| CURVE R = {CURVE_RADIUS_CM:g} cm, {label('curve', '°')}, mean \\|heading error\\| | "
        + " | ".join(listed(c, "°") for c in curve)
        + " | ≤ 6° |",
        f"| CURVE R = {CURVE_RADIUS_CM:g} cm, {' / '.join(f'{s:g}' for s in near)}°, mean position error | "
        + " | ".join(listed(c, " cm") for c in curve_position)
        + " | ≤ 4 cm |",
        "| demo course, closure in odometry | "
        + " | ".join(f"{sig(a[0])} cm, {sig(b[0])}°" for a, b in zip(course_cm[:2], course_deg, strict=False))
        + " | — | ≤ 2 cm, 5° |",
        "| demo course, true closure | "
        + " | ".join(f"{sig(a[0])} cm, {sig(b[0])}°" for a, b in zip(true_cm, true_deg, strict=True))
        + " | ≤ 1.25 × floor |",
        f"| figure time, corrections included | ≤ {ratio:.2f}× `{BASELINE}` | 1 | — | ≤ 1.5× |",
    ]
    return "\n".join(table) + "\n"


def _time(rows: Sequence[Row], ours: Row) -> float:
    """The baseline's time in the same cell."""
    for r in rows:
        if (r.controller, r.figure, r.size, r.power) == (BASELINE, ours.figure, ours.size, ours.power):
            return r.time_s
    return math.nan


def _mean(values: Sequence[float]) -> float:
    return sum(values) / len(values) if values else math.nan


# -- the demo course (`lejon demo`) ------------------------------------------------------------------


def demo(ends: Sequence[tuple[ControllerName, Pose, Pose]], profile: str, seed: int) -> str:
    """The demo course's closure per controller: (controller, odometric end, true end), global."""
    lines = [
        f"| the demo's closed course, {profile.upper()}, seed {seed}, `lejon demo --lockstep` | "
        "closure in odometry | true closure |",
        "| --- | --- | --- |",
    ]
    for controller, odometric, true in ends:
        name = f"`{controller}`" + (" (the 2006 controller)" if controller == BASELINE else "")
        lines.append(f"| {name} | {_closure(odometric)} | {_closure(true)} |")
    return "\n".join(lines) + "\n"


def _closure(end: Pose) -> str:
    """Distance from the start and the heading off the commanded full turn (360°)."""
    return _minus(f"{math.hypot(end.x_cm, end.y_cm):.2f} cm, {end.theta_deg - 360.0:+.1f}°")


def demo_ends(
    profile: DriveParameters, course: Sequence[Figure], seed: int
) -> list[tuple[ControllerName, Pose, Pose]]:
    """Each headline controller's end of the course, as `lejon demo --lockstep` drives it (the
    harness gives the same poses to the bit, tests/client/test_demo.py)."""
    from services.harness.lockstep import simulate

    out = []
    for controller in HEADLINE_CONTROLLERS:
        result = simulate(profile, course, controller=controller, seed=seed)
        out.append((controller, result.odometry, result.truth))
    return out


# -- the curve table 4.5 (`lejon calibrate`) ---------------------------------------------------------


def curves(calibrations: Sequence[tuple[str, Calibration]]) -> str:
    """Table 4.5's M (x, y cm, θ °) per power level at 45° and 180°: the 2006 robot's beside each
    profile's simulated robot."""
    names = [name for name, _ in calibrations]
    head = ["P"]
    for angle in CURVE_ANGLES:
        head += [f"{angle:g}° 2006 M", *(f"`{n}`" for n in names)]
    lines = ["| " + " | ".join(head) + " |", "|" + " --- |" * len(head)]
    by_cell = [{(c.power, c.angle): c for c in cal.curve} for _, cal in calibrations]
    for power in sorted({p for p, _ in by_cell[0]}):
        row = [str(power)]
        for angle in CURVE_ANGLES:
            first = by_cell[0][(power, angle)]
            row.append(_m(first.seed_m))
            row += [_m(cells[(power, angle)].sim_m) for cells in by_cell]
        lines.append("| " + " | ".join(row) + " |")
    return "\n".join(lines) + "\n"


def _m(pose: tuple[float, float, float]) -> str:
    x, y, theta = pose
    return _minus(f"{x:.1f}, {y:.1f}, {math.floor(theta + 0.5)}")  # whole degrees, halves up


# -- the blocks in a file -----------------------------------------------------------------------------


def block(text: str, name: str) -> str:
    """The content between a block's markers."""
    begin = BEGIN.format(name=name)
    match = re.search(re.escape(begin) + r"\n(.*?)" + re.escape(END), text, flags=re.DOTALL)
    if match is None:
        raise InvalidInput("readme", f"no block {begin} … {END} in the file")
    return match.group(1)


def replace(text: str, name: str, content: str) -> str:
    """The text with a block's content replaced (InvalidInput when the markers are missing)."""
    old = block(text, name)
    begin = BEGIN.format(name=name)
    return text.replace(f"{begin}\n{old}{END}", f"{begin}\n{content}{END}", 1)


def write(path: Path, name: str, content: str) -> bool:
    """Write a block into the file; whether it changed."""
    try:
        text = path.read_text()
    except OSError as error:
        raise InvalidInput("readme", f"cannot read {path}: {error.strerror}") from None
    new = replace(text, name, content)
    if new != text:
        path.write_text(new)
    return new != text
