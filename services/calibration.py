"""Calibration of the simulated robot against the 2006 measurements (seed chapter 4).

Runs every cell of tables 4.1 (TRANSLATE, lejon2006) and 4.3 (ROTATE, lejon2006) and the
RotationNavigator baseline of tables 4.2/4.4 (open-loop) on a batch of robots, many seeds per
cell, and sets the simulator's means beside the seed's: M is the measured (here: ground truth)
value, B the value the drive computed (here: the steerer's odometry). Pure: no I/O.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from lejon_bus.kinematics import FloatArray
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

# Table 4.2: TRANSLATE with the RotationNavigator, measured x for 50 and 200 cm (B ≈ target).
TABLE_4_2_X: dict[int, tuple[float, float]] = {
    0: (43, 168),
    1: (45.33, 171),
    2: (47, 170),
    3: (46.67, 174),
    4: (47.67, 173.67),
    5: (48, 173.67),
    6: (47.67, 174),
    7: (47.67, 175),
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
            "abs_theta_deg": float(np.mean(np.abs(result.truth_theta_deg[part]))),
            "odo_y_cm": float(np.mean(result.odo_y[part])),
            "abs_odo_theta_deg": float(np.mean(np.abs(result.odo_theta_deg[part]))),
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
) -> list[Cell]:
    figures: list[Figure] = []
    for power, target, _, _ in cells:
        figures.extend([make(target, power=power)] * seeds)
    seed_list = [s for _ in cells for s in range(seeds)]
    result = simulate_batch(profile, figures, seed_list, controller=controller)
    if make is Translate:
        return _cells(result, cells, seeds, result.truth_x, result.odo_x)
    return _cells(result, cells, seeds, result.truth_theta_deg, result.odo_theta_deg)


def calibrate(profile: DriveParameters, seeds: int = 10) -> Calibration:
    """Every cell of tables 4.1–4.4 on `seeds` robots (seeds 0..seeds−1) each."""
    translate = [
        (p, float(d), TABLE_4_1[p][j][0], TABLE_4_1[p][j][1]) for p in POWERS for j, d in enumerate(DISTANCES)
    ]
    rotate = [
        (p, float(a), TABLE_4_3[p][j][0], TABLE_4_3[p][j][1]) for p in POWERS for j, a in enumerate(ANGLES)
    ]
    open_translate = [
        (p, float(d), TABLE_4_2_X[p][j], float(d)) for p in POWERS for j, d in enumerate((50, 200))
    ]
    open_rotate = [(p, float(a), TABLE_4_4[p][j], float(a)) for p in POWERS for j, a in enumerate(ANGLES)]
    return Calibration(
        seeds,
        _run(profile, translate, Translate, seeds, "lejon2006"),
        _run(profile, rotate, Rotate, seeds, "lejon2006"),
        _run(profile, open_translate, Translate, seeds, "open-loop"),
        _run(profile, open_rotate, Rotate, seeds, "open-loop"),
    )


def _num(value: float | None) -> str:
    return "n.e." if value is None else f"{value:.1f}"


def markdown(cal: Calibration, command: str = "lejon calibrate") -> str:
    """The side-by-side tables (seed vs simulator) for the README."""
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
        "Open loop (the RotationNavigator's character, tables 4.2/4.4): seed M | sim M | sim B, "
        "and the simulator's mean |θ| at the end of a TRANSLATE."
    )
    lines.append("")
    lines += _table(
        cal.open_translate, (50, 200), "TRANSLATE x (cm), open-loop — table 4.2", "cm", extra=True
    )
    lines += _table(cal.open_rotate, ANGLES, "ROTATE θ (°), open-loop — table 4.4", "°")
    return "\n".join(lines) + "\n"


def _table(
    cells: list[Cell], targets: Sequence[int], title: str, unit: str, extra: bool = False
) -> list[str]:
    head = "| P | " + " | ".join(f"{t}{unit} seed M | sim M | seed B | sim B" for t in targets)
    if extra:
        head = "| P | " + " | ".join(f"{t}{unit} seed M | sim M | sim B | sim abs θ" for t in targets)
    cols = head.count("|")
    lines = [f"**{title}**", "", head + " |", "|" + " --- |" * cols]
    for power in POWERS:
        row = [c for c in cells if c.power == power]
        parts = []
        for c in row:
            if extra:
                parts.append(
                    f"{_num(c.seed_m)} | {c.sim_m:.1f} | {c.sim_b:.1f} | {c.extra['abs_theta_deg']:.1f}"
                )
            else:
                parts.append(f"{_num(c.seed_m)} | {c.sim_m:.1f} | {_num(c.seed_b)} | {c.sim_b:.1f}")
        lines.append(f"| {power} | " + " | ".join(parts) + " |")
    lines.append("")
    return lines
