"""Calibration of the simulated robot against the 2006 measurements (the 2006 report's chapter 4).

Runs every cell of tables 4.1 (TRANSLATE, lejon2006) and 4.3 (ROTATE, lejon2006), the published
columns of table 4.5 (CURVE R = 50 cm, 45° and 180°, lejon2006) and the RotationNavigator
baseline of tables 4.2/4.4 (open-loop) on a batch of robots, many seeds per
cell, and sets the simulator's means beside the 2006 report's: M is the measured (here: ground truth)
value, B the value the drive computed (here: the steerer's odometry, or the navigator's own
estimate). Each table runs the stop rule of its 2006 software: lejON's Steerer checked the
target ticks in its timer (`stop = "sample"`), the RotationNavigator polled the sensors in a
loop (`stop = "tick"`, the default). Pure: no I/O.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from functools import cache

import msgspec
import numpy as np

from lejon_bus.kinematics import Constants, FloatArray
from schemas.figures import Curve, Figure, Rotate, Translate
from schemas.profile import ControllerName, DriveParameters
from services.calibration.measurement_csv import Measurement, read_table
from services.harness.batch import BatchResult, simulate_batch

POWERS = tuple(range(8))
DISTANCES = (50, 100, 200, 400)
ANGLES = (45, 90, 180, 360)

SeedCell = tuple[int, float, float | None, float | None]
"""(power, target, 2006 M, 2006 B) of one cell of a the report's tables."""


@cache
def seed_table(name: str) -> tuple[Measurement, ...]:
    """A table of the 2006 report shipped as package data (services/calibration/tables_2006/NAME.csv)."""
    return tuple(read_table(name))


NAVIGATOR_WHEEL_DIAMETER_CM = 7.97
"""The wheel diameter the RotationNavigator of tables 4.2/4.4 computed with (fitted): its runs
ended 12-14 % short in translation and in rotation alike, while it reported the target. One
constant explains both tables. It is a setting of the 2006 baseline run (a wheel diameter, or
equally a gear ratio or counts per turn, 14 % off), not a property of DIDI: the simulated robot
is the same one that drives tables 4.1/4.3."""

TRANSLATE_TOLERANCE_CM = 3.0
ROTATE_TOLERANCE_DEG = 10.0
CURVE_TOLERANCE_CM = 6.0
CURVE_TOLERANCE_DEG = 12.0
CURVE_COUNTED = range(2, 8)
"""Table 4.5's cells counted against the tolerance; P0–P1 are shown for their character."""

Pose3 = tuple[float, float, float]


@dataclass(frozen=True)
class CurveCell:
    """One CURVE of table 4.5: the 2006 report's M and B poses (x cm, y cm, θ °) against the simulator's
    means over the seeds."""

    power: int
    angle: float
    seed_m: Pose3
    seed_b: Pose3
    sim_m: Pose3
    sim_b: Pose3

    def within(self) -> bool:
        """Every x, y, θ of M and B within ±6 cm / ±12° of the 2006 report's."""
        limits = (CURVE_TOLERANCE_CM, CURVE_TOLERANCE_CM, CURVE_TOLERANCE_DEG)
        pairs = zip((*self.sim_m, *self.sim_b), (*self.seed_m, *self.seed_b), limits * 2, strict=True)
        return all(abs(sim - seed) <= limit for sim, seed, limit in pairs)


@dataclass(frozen=True)
class Cell:
    """One figure at one power level: simulator means over the seeds against the 2006 report's values."""

    power: int
    target: float
    seed_m: float | None
    seed_b: float | None
    sim_m: float
    sim_b: float
    sim_m_sd: float
    extra: dict[str, float]


@dataclass(frozen=True)
class Calibration:
    seeds: int
    translate: list[Cell]
    rotate: list[Cell]
    open_translate: list[Cell]
    open_rotate: list[Cell]
    curve: list[CurveCell]

    def translate_deviation(self) -> float:
        """Largest |sim − seed| over the M and B of every TRANSLATE cell of table 4.1."""
        return max(max(abs(c.sim_m - _f(c.seed_m)), abs(c.sim_b - _f(c.seed_b))) for c in self.translate)

    def translate_within(self) -> int:
        """TRANSLATE cells of table 4.1 whose M and B are both within the target of the 2006 report's."""
        return sum(
            abs(c.sim_m - _f(c.seed_m)) <= TRANSLATE_TOLERANCE_CM
            and abs(c.sim_b - _f(c.seed_b)) <= TRANSLATE_TOLERANCE_CM
            for c in self.translate
        )

    def curve_within(self) -> tuple[int, int]:
        """(cells within, cells counted) of table 4.5 at P2–P7."""
        counted = [c for c in self.curve if c.power in CURVE_COUNTED]
        return sum(c.within() for c in counted), len(counted)

    def rotate_overshoot(self) -> dict[float, tuple[float, float, float, float]]:
        """Per angle: mean overshoot over the power levels, (2006 M, sim M, 2006 B, sim B)."""
        out = {}
        for angle in ANGLES:
            cells = [c for c in self.rotate if c.target == angle]
            out[float(angle)] = (
                float(np.mean([_f(c.seed_m) for c in cells])) - angle,
                float(np.mean([c.sim_m for c in cells])) - angle,
                float(np.mean([_f(c.seed_b) for c in cells])) - angle,
                float(np.mean([c.sim_b for c in cells])) - angle,
            )
        return out


def _f(value: float | None) -> float:
    return float("nan") if value is None else value


def _cells(
    result: BatchResult,
    figures: Sequence[SeedCell],
    seeds: int,
    m: FloatArray,
    b: FloatArray,
) -> list[Cell]:
    cells = []
    for i, (power, target, seed_m, seed_b) in enumerate(figures):
        part = slice(i * seeds, (i + 1) * seeds)
        extra = {
            "y_cm": float(np.mean(result.truth_y[part])),
            "abs_y_cm": float(np.mean(np.abs(result.truth_y[part]))),
            "theta_deg": float(np.mean(result.truth_theta_deg[part])),
            "abs_theta_deg": float(np.mean(np.abs(result.truth_theta_deg[part]))),
        }
        cells.append(
            Cell(
                power,
                target,
                seed_m,
                seed_b,
                float(np.mean(m[part])),
                float(np.mean(b[part])),
                float(np.std(m[part])),
                extra,
            )
        )
    return cells


def _run(
    profile: DriveParameters,
    cells: Sequence[SeedCell],
    make: type[Translate] | type[Rotate],
    seeds: int,
    controller: ControllerName,
    navigator: bool = False,
    first_seed: int = 0,
) -> list[Cell]:
    """B is the steerer's odometry, or with `navigator` the RotationNavigator's own estimate."""
    figures: list[Figure] = []
    for power, target, _, _ in cells:
        figures.extend([make(target, power=power)] * seeds)
    seed_list = [s for _ in cells for s in range(first_seed, first_seed + seeds)]
    result = simulate_batch(profile, figures, seed_list, controller=controller, correct=False)  # 2006: none
    targets = np.repeat([t for _, t, _, _ in cells], seeds).astype(np.float64)
    if make is Translate:
        b = navigator_estimate(profile, result, make, targets) if navigator else result.odo_x
        return _cells(result, cells, seeds, result.truth_x, b)
    b = navigator_estimate(profile, result, make, targets) if navigator else result.odo_theta_deg
    return _cells(result, cells, seeds, result.truth_theta_deg, b)


def _run_curves(profile: DriveParameters, seeds: int, first_seed: int = 0) -> list[CurveCell]:
    """Table 4.5's published cells, lejon2006 without MoveMentor (2006: none)."""
    rows = [r for r in seed_table("table_4_5") if isinstance(r.figure, Curve)]
    figures: list[Figure] = [r.figure for r in rows for _ in range(seeds)]
    seed_list = list(range(first_seed, first_seed + seeds)) * len(rows)
    result = simulate_batch(profile, figures, seed_list, controller="lejon2006", correct=False)
    cells = []
    for i, r in enumerate(rows):
        part = slice(i * seeds, (i + 1) * seeds)
        m = (result.truth_x[part], result.truth_y[part], result.truth_theta_deg[part])
        b = (result.odo_x[part], result.odo_y[part], result.odo_theta_deg[part])
        cells.append(
            CurveCell(
                r.power,
                r.size,
                (_f(r.m[0]), _f(r.m[1]), _f(r.m[2])),
                (_f(r.b[0]), _f(r.b[1]), _f(r.b[2])),
                (float(np.mean(m[0])), float(np.mean(m[1])), float(np.mean(m[2]))),
                (float(np.mean(b[0])), float(np.mean(b[1])), float(np.mean(b[2]))),
            )
        )
    return cells


def navigator_setup(profile: DriveParameters, wheel_diameter_cm: float) -> DriveParameters:
    """The same robot under a navigator that computes with another wheel diameter: its target
    ticks and its estimate scale by D/D_nav, the physical wheel stays what it is."""
    scale = profile.sim.rolling_diameter_scale * profile.wheel_diameter_cm / wheel_diameter_cm
    sim = msgspec.structs.replace(profile.sim, rolling_diameter_scale=scale)
    return msgspec.structs.replace(profile, wheel_diameter_cm=wheel_diameter_cm, stop="tick", sim=sim)


def navigator_estimate(
    profile: DriveParameters, result: BatchResult, make: type[Translate] | type[Rotate], targets: FloatArray
) -> FloatArray:
    """The RotationNavigator's own estimate: for a TRANSLATE the mean of the wheel ticks over TPC,
    straight ahead (it does not see a heading change, table 4.2: B y = B θ = 0); for a ROTATE the
    commanded angle (table 4.4: B = the target)."""
    if make is Rotate:
        return targets
    return np.asarray(result.ticks.mean(axis=1) / Constants.of(profile).tpc, dtype=np.float64)


def calibrate(profile: DriveParameters, seeds: int = 10, first_seed: int = 0) -> Calibration:
    """Every cell of tables 4.1–4.4 and the published ones of 4.5 (tables_2006/) on `seeds`
    robots (seeds first_seed..first_seed + seeds − 1) each: other seeds are a held-out check."""
    translate = [(r.power, r.size, r.m[0], r.b[0]) for r in seed_table("table_4_1")]
    rotate = [(r.power, r.size, r.m[2], r.b[2]) for r in seed_table("table_4_3")]
    open_translate = [(r.power, r.size, r.m[0], r.b[0]) for r in seed_table("table_4_2")]
    # the navigator's B is the commanded angle, also where the 2006 report did not evaluate M (n.e.)
    open_rotate = [(r.power, r.size, r.m[2], r.size) for r in seed_table("table_4_4")]
    lejon = msgspec.structs.replace(profile, stop="sample")  # the 2006 Steerer's timer (3.3.4)
    nav = navigator_setup(profile, NAVIGATOR_WHEEL_DIAMETER_CM)  # a polling loop: the tick
    return Calibration(
        seeds,
        _run(lejon, translate, Translate, seeds, "lejon2006", first_seed=first_seed),
        _run(lejon, rotate, Rotate, seeds, "lejon2006", first_seed=first_seed),
        _run(nav, open_translate, Translate, seeds, "open-loop", navigator=True, first_seed=first_seed),
        _run(nav, open_rotate, Rotate, seeds, "open-loop", navigator=True, first_seed=first_seed),
        _run_curves(lejon, seeds, first_seed),
    )


def _num(value: float | None) -> str:
    return "n.e." if value is None else f"{value:.1f}"


def markdown(cal: Calibration, command: str = "lejon calibrate") -> str:
    """The side-by-side tables (the 2006 report vs the simulator) of docs/tools/calibrate.md."""
    lines = [
        f"`{command}` — means over {cal.seeds} seeds per cell; "
        "M: measured (here the ground truth), B: computed by the drive (here the odometry).",
        "",
    ]
    lines += _table(cal.translate, DISTANCES, "TRANSLATE x (cm), lejon2006 — table 4.1", "cm")
    lines.append(
        f"Largest deviation of a TRANSLATE cell (M or B): {cal.translate_deviation():.1f} cm "
        f"(target ±{TRANSLATE_TOLERANCE_CM:g} cm); {cal.translate_within()} of {len(cal.translate)} cells "
        "within the target in both M and B."
    )
    lines.append("")
    lines += _table(cal.rotate, ANGLES, "ROTATE θ (°), lejon2006 — table 4.3", "°")
    lines += [
        "| angle | seed M overshoot | sim M overshoot | seed B overshoot | sim B overshoot |",
        "| --- | --- | --- | --- | --- |",
    ]
    for angle, (sm, im, sb, ib) in cal.rotate_overshoot().items():
        lines.append(f"| {angle:g}° | {sm:.1f} | {im:.1f} | {sb:.1f} | {ib:.1f} |")
    lines.append(
        "(overshoot averaged over the power levels; "
        f"target ±{ROTATE_TOLERANCE_DEG:g}° of the 2006 report's M)"
    )
    lines.append("")
    lines += _curve_table(cal)
    lines.append(
        "Open loop — the RotationNavigator of tables 4.2/4.4: the `open-loop` steerer (no drift "
        "control, each wheel braked on its target tick) computing with the navigator's wheel "
        f"diameter {NAVIGATOR_WHEEL_DIAMETER_CM:g} cm; B is the navigator's own estimate (straight ahead, "
        "the commanded angle)."
    )
    lines.append("")
    lines += _table(cal.open_translate, (50, 200), "TRANSLATE x (cm), open-loop — table 4.2", "cm")
    lines += _character(cal.open_translate)
    lines += _table(cal.open_rotate, ANGLES, "ROTATE θ (°), open-loop — table 4.4", "°")
    return "\n".join(lines) + "\n"


def _pose(p: Pose3) -> str:
    return f"{p[0]:.1f}, {p[1]:.1f}, {p[2]:.1f}"


def _curve_table(cal: Calibration) -> list[str]:
    """Table 4.5's published columns: 2006 M/B beside sim M/B (x cm, y cm, θ °), ✓/✗ per cell."""
    angles = sorted({c.angle for c in cal.curve})
    head = "| P | " + " | ".join(f"{a:g}° seed M | sim M | seed B | sim B | within" for a in angles)
    lines = [
        "**CURVE R = 50 cm, lejon2006 — table 4.5 (x cm, y cm, θ °)**",
        "",
        head + " |",
        "|" + " --- |" * head.count("|"),
    ]
    for power in POWERS:
        parts = []
        for c in sorted((c for c in cal.curve if c.power == power), key=lambda c: c.angle):
            mark = ("✓" if c.within() else "✗") if power in CURVE_COUNTED else "–"
            poses = (_pose(c.seed_m), _pose(c.sim_m), _pose(c.seed_b), _pose(c.sim_b))
            parts.append(" | ".join(poses) + f" | {mark}")
        lines.append(f"| {power} | " + " | ".join(parts) + " |")
    ok, total = cal.curve_within()
    lines += [
        "",
        f"{ok} of {total} CURVE cells at P{CURVE_COUNTED.start}–P{CURVE_COUNTED.stop - 1} within "
        f"±{CURVE_TOLERANCE_CM:g} cm and ±{CURVE_TOLERANCE_DEG:g}° of the 2006 report's M and B (x, y and θ "
        "each; P0–P1 are shown, not counted).",
        "",
    ]
    return lines


def _character(cells: list[Cell]) -> list[str]:
    """What the navigator does not see: y and θ at the end of its TRANSLATE (the 2006 report: means
    of 3 runs)."""
    head = "| P | " + " | ".join(
        f"{d}cm seed y | sim y | sim abs y | seed θ | sim θ | sim abs θ" for d in (50, 200)
    )
    lines = ["**TRANSLATE y (cm) and θ (°), open-loop — table 4.2 (B y = B θ = 0)**", "", head + " |"]
    lines.append("|" + " --- |" * head.count("|"))
    seed = {(r.power, r.size): r.m for r in seed_table("table_4_2")}
    for power in POWERS:
        parts = []
        for c in (c for c in cells if c.power == power):
            _, seed_y, seed_theta = seed[(power, c.target)]
            e = c.extra
            parts.append(
                f"{_num(seed_y)} | {e['y_cm']:.1f} | {e['abs_y_cm']:.1f} | "
                f"{_num(seed_theta)} | {e['theta_deg']:.1f} | {e['abs_theta_deg']:.1f}"
            )
        lines.append(f"| {power} | " + " | ".join(parts) + " |")
    lines.append("")
    return lines


def _table(cells: list[Cell], targets: Sequence[int], title: str, unit: str) -> list[str]:
    head = "| P | " + " | ".join(f"{t}{unit} seed M | sim M | seed B | sim B" for t in targets)
    cols = head.count("|")
    lines = [f"**{title}**", "", head + " |", "|" + " --- |" * cols]
    for power in POWERS:
        row = [c for c in cells if c.power == power]
        parts = [f"{_num(c.seed_m)} | {c.sim_m:.1f} | {_num(c.seed_b)} | {c.sim_b:.1f}" for c in row]
        lines.append(f"| {power} | " + " | ".join(parts) + " |")
    lines.append("")
    return lines
