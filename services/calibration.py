"""Calibration of the simulated robot against the 2006 measurements (seed chapter 4).

Runs every cell of tables 4.1 (TRANSLATE, lejon2006) and 4.3 (ROTATE, lejon2006) and the
RotationNavigator baseline of tables 4.2/4.4 (open-loop) on a batch of robots, many seeds per
cell, and sets the simulator's means beside the seed's: M is the measured (here: ground truth)
value, B the value the drive computed (here: the steerer's odometry, or the navigator's own
estimate). Each table runs the stop rule of its 2006 software: lejON's Steerer checked the
target ticks in its timer (`stop = "sample"`), the RotationNavigator polled the sensors in a
loop (`stop = "tick"`, the default). Pure: no I/O.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import msgspec
import numpy as np

from lejon_bus.kinematics import Constants, FloatArray
from schemas.figures import Figure, Rotate, Translate
from schemas.profile import ControllerName, DriveParameters
from services.harness import BatchResult, simulate_batch

POWERS = tuple(range(8))
DISTANCES = (50, 100, 200, 400)
ANGLES = (45, 90, 180, 360)

# Table 4.1: TRANSLATE with lejON, x in cm, per power level 0..7: (M, B) for 50, 100, 200, 400 cm.
TABLE_4_1: dict[int, tuple[tuple[float, float], ...]] = {
    0: ((55, 54), (107, 106.4), (202.6, 203.2), (399.8, 403)),
    1: ((57.6, 55), (105.8, 103.6), (204, 205), (399.8, 403.6)),
    2: ((58.6, 57), (105, 104), (204.6, 205), (398.8, 403)),
    3: ((56.8, 54.8), (105, 103.8), (204.4, 204.8), (399.6, 403.4)),
    4: ((56.2, 54.4), (106.4, 105.4), (203.2, 203.8), (400.4, 403.6)),
    5: ((56, 54.2), (107.6, 106.4), (203.4, 204.4), (399.4, 403.8)),
    6: ((57, 55), (107, 106), (203.2, 204.6), (398.8, 402.2)),
    7: ((57, 55.4), (106.4, 105.6), (204.2, 205.6), (397.8, 401.4)),
}

# Table 4.3: ROTATE with lejON, heading in degrees: (M, B) for 45, 90, 180, 360°.
TABLE_4_3: dict[int, tuple[tuple[float, float], ...]] = {
    0: ((68.4, 71.6), (133.4, 133), (209.4, 216.4), (386.4, 395.6)),
    1: ((68.4, 71.8), (135.6, 134.4), (201.2, 203), (385.6, 394.2)),
    2: ((84.4, 84.2), (120, 121.2), (212.2, 213), (395.6, 405.4)),
    3: ((95.4, 96.8), (132.4, 136.6), (222.6, 227.6), (382.6, 388.6)),
    4: ((94, 98), (143, 147.2), (226.6, 225.6), (388, 397.4)),
    5: ((74.2, 77.2), (114, 116), (210.2, 213.2), (395.4, 406.6)),
    6: ((69.8, 68.2), (110, 114), (208, 212.2), (406.4, 417.4)),
    7: ((74.4, 74.4), (115.4, 116), (208.6, 214.8), (397.8, 409.2)),
}

# Table 4.2: TRANSLATE with the RotationNavigator, per power level: (M x, B x, M y, M θ) for
# 50 and 200 cm (B y = B θ = 0: the navigator does not see them).
TABLE_4_2: dict[int, tuple[tuple[float, float, float, float], ...]] = {
    0: ((43, 49, 0.67, 0), (168, 199, -1.33, 0)),
    1: ((45.33, 50.3, -0.67, 0), (171, 200, -5, -1.67)),
    2: ((47, 50.67, 0, -3.33), (170, 200.67, 1, 0)),
    3: ((46.67, 50.67, -1, -3.33), (174, 201, -9, -1.67)),
    4: ((47.67, 51, 0, -3.33), (173.67, 200.67, -14, -3.33)),
    5: ((48, 51, -1.67, -5), (173.67, 200.67, 0.67, 1.67)),
    6: ((47.67, 49, -1.67, -1.67), (174, 200.67, -13.33, -3.33)),
    7: ((47.67, 50.67, -4.67, -5), (175, 201.67, 1.67, 5)),
}

# Table 4.4: ROTATE with the RotationNavigator, measured heading (None: not evaluated).
TABLE_4_4: dict[int, tuple[float | None, ...]] = {
    0: (148.33, None, None, None),
    1: (50, 95, 213.3, 385),
    2: (50, 98.3, 188.3, 341.6),
    3: (53.3, 101.6, 180, 331.6),
    4: (55.67, 100, 183.33, 330),
    5: (55.67, 101.67, 181.67, 330),
    6: (59, 103.33, 181.67, 331.67),
    7: (58, 99, 180, 338.33),
}

NAVIGATOR_WHEEL_DIAMETER_CM = 7.97
"""The wheel diameter the RotationNavigator of tables 4.2/4.4 computed with (fitted): its runs
ended 12-14 % short in translation and in rotation alike, while it reported the target. One
constant explains both tables. It is a setting of the 2006 baseline run (a wheel diameter, or
equally a gear ratio or counts per turn, 14 % off), not a property of DIDI: the simulated robot
is the same one that drives tables 4.1/4.3."""

TRANSLATE_TOLERANCE_CM = 3.0
ROTATE_TOLERANCE_DEG = 10.0


@dataclass(frozen=True)
class Cell:
    """One figure at one power level: simulator means over the seeds against the seed's values."""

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

    def translate_deviation(self) -> float:
        """Largest |sim − seed| over the M and B of every TRANSLATE cell of table 4.1."""
        return max(max(abs(c.sim_m - _f(c.seed_m)), abs(c.sim_b - _f(c.seed_b))) for c in self.translate)

    def translate_within(self) -> int:
        """TRANSLATE cells of table 4.1 whose M and B are both within the target of the seed's."""
        return sum(
            abs(c.sim_m - _f(c.seed_m)) <= TRANSLATE_TOLERANCE_CM
            and abs(c.sim_b - _f(c.seed_b)) <= TRANSLATE_TOLERANCE_CM
            for c in self.translate
        )

    def rotate_overshoot(self) -> dict[float, tuple[float, float, float, float]]:
        """Per angle: mean overshoot over the power levels, (seed M, sim M, seed B, sim B)."""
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
    figures: Sequence[tuple[int, float, float | None, float | None]],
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
    cells: Sequence[tuple[int, float, float | None, float | None]],
    make: type[Translate] | type[Rotate],
    seeds: int,
    controller: ControllerName,
    navigator: bool = False,
) -> list[Cell]:
    """B is the steerer's odometry, or with `navigator` the RotationNavigator's own estimate."""
    figures: list[Figure] = []
    for power, target, _, _ in cells:
        figures.extend([make(target, power=power)] * seeds)
    seed_list = [s for _ in cells for s in range(seeds)]
    result = simulate_batch(profile, figures, seed_list, controller=controller)
    targets = np.repeat([t for _, t, _, _ in cells], seeds).astype(np.float64)
    if make is Translate:
        b = navigator_estimate(profile, result, make, targets) if navigator else result.odo_x
        return _cells(result, cells, seeds, result.truth_x, b)
    b = navigator_estimate(profile, result, make, targets) if navigator else result.odo_theta_deg
    return _cells(result, cells, seeds, result.truth_theta_deg, b)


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


def calibrate(profile: DriveParameters, seeds: int = 10) -> Calibration:
    """Every cell of tables 4.1–4.4 on `seeds` robots (seeds 0..seeds−1) each."""
    translate = [
        (p, float(d), TABLE_4_1[p][j][0], TABLE_4_1[p][j][1]) for p in POWERS for j, d in enumerate(DISTANCES)
    ]
    rotate = [
        (p, float(a), TABLE_4_3[p][j][0], TABLE_4_3[p][j][1]) for p in POWERS for j, a in enumerate(ANGLES)
    ]
    open_translate = [
        (p, float(d), TABLE_4_2[p][j][0], TABLE_4_2[p][j][1]) for p in POWERS for j, d in enumerate((50, 200))
    ]
    open_rotate = [(p, float(a), TABLE_4_4[p][j], float(a)) for p in POWERS for j, a in enumerate(ANGLES)]
    lejon = msgspec.structs.replace(profile, stop="sample")  # the 2006 Steerer's timer (3.3.4)
    nav = navigator_setup(profile, NAVIGATOR_WHEEL_DIAMETER_CM)  # a polling loop: the tick
    return Calibration(
        seeds,
        _run(lejon, translate, Translate, seeds, "lejon2006"),
        _run(lejon, rotate, Rotate, seeds, "lejon2006"),
        _run(nav, open_translate, Translate, seeds, "open-loop", navigator=True),
        _run(nav, open_rotate, Rotate, seeds, "open-loop", navigator=True),
    )


def _num(value: float | None) -> str:
    return "n.e." if value is None else f"{value:.1f}"


def markdown(cal: Calibration, command: str = "lejon calibrate") -> str:
    """The side-by-side tables (seed vs simulator) of docs/calibration.md."""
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
        f"(overshoot averaged over the power levels; target ±{ROTATE_TOLERANCE_DEG:g}° of the seed's M)"
    )
    lines.append("")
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


def _character(cells: list[Cell]) -> list[str]:
    """What the navigator does not see: y and θ at the end of its TRANSLATE (seed: means of 3 runs)."""
    head = "| P | " + " | ".join(
        f"{d}cm seed y | sim y | sim abs y | seed θ | sim θ | sim abs θ" for d in (50, 200)
    )
    lines = ["**TRANSLATE y (cm) and θ (°), open-loop — table 4.2 (B y = B θ = 0)**", "", head + " |"]
    lines.append("|" + " --- |" * head.count("|"))
    for power in POWERS:
        parts = []
        for j, c in enumerate(c for c in cells if c.power == power):
            _, _, seed_y, seed_theta = TABLE_4_2[power][j]
            e = c.extra
            parts.append(
                f"{seed_y:.1f} | {e['y_cm']:.1f} | {e['abs_y_cm']:.1f} | "
                f"{seed_theta:.1f} | {e['theta_deg']:.1f} | {e['abs_theta_deg']:.1f}"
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
