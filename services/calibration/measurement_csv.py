"""Measurement tables: end poses of figures driven by a robot, as CSV (docs/reference/measurements.md).

One row per cell: the figure (`translate`, `rotate`, `curve`), its size (cm, degrees, or
"RADIUS ANGLE" for a curve), the power level, the software that drove it (a steerer controller
or `rotation-navigator`, the LeJOS baseline of the 2006 report's tables 4.2/4.4), the stop rule, the
measured (M) and the drive's computed (B) end pose x/y/θ relative to the start (empty: not
measured), and the number of runs averaged. Lines starting with `#` are comments. The 2006 report's
tables ship as package data (`services/calibration/tables_2006/table_4_N.csv`). Parsing is pure; `read_table`
reads a file or a shipped table.
"""

from __future__ import annotations

import csv
from dataclasses import dataclass
from importlib import resources
from pathlib import Path
from typing import Literal, get_args

from lejon_bus.errors import InvalidInput
from lejon_bus.figures import Primitive
from schemas.figures import Curve, Rotate, Translate
from schemas.profile import ControllerName, StopRule

Software = ControllerName | Literal["rotation-navigator"]
"""A steerer controller, or the LeJOS RotationNavigator of the 2006 report's baseline (open loop, its
own wheel diameter and estimate: services.calibration.calibrate.navigator_setup)."""

COLUMNS = (
    "figure",
    "size",
    "power",
    "controller",
    "stop",
    "m_x_cm",
    "m_y_cm",
    "m_theta_deg",
    "b_x_cm",
    "b_y_cm",
    "b_theta_deg",
    "runs",
)
POSE = ("x_cm", "y_cm", "theta_deg")
SHIPPED = ("table_4_1", "table_4_2", "table_4_3", "table_4_4", "table_4_5")
SEED_TABLES = SHIPPED[:4]
"""`--measurements seed`: the 2006 report's tables 4.1-4.4 (4.5 is the curve table)."""

_DATA = resources.files("services.calibration") / "tables_2006"
_SOFTWARE: tuple[str, ...] = (*get_args(ControllerName), "rotation-navigator")

Triple = tuple[float | None, float | None, float | None]


@dataclass(frozen=True)
class Measurement:
    """One cell: what a robot did, M (measured) and B (computed by its drive), x/y/θ."""

    figure: Primitive
    controller: Software
    stop: StopRule
    m: Triple
    b: Triple
    runs: int

    @property
    def power(self) -> int:
        assert self.figure.power is not None
        return self.figure.power

    @property
    def size(self) -> float:
        """Distance (cm) of a TRANSLATE, angle (°) of a ROTATE or CURVE."""
        return self.figure.distance_cm if isinstance(self.figure, Translate) else self.figure.angle_deg

    def label(self) -> str:
        f = self.figure
        size = f"{f.radius_cm:g} {f.angle_deg:g}" if isinstance(f, Curve) else f"{self.size:g}"
        return f"{type(f).__name__.lower()} {size} P{self.power} {self.controller}/{self.stop}"


def _number(text: str, field: str) -> float | None:
    if not text.strip():
        return None
    try:
        value = float(text)
    except ValueError:
        raise InvalidInput(field, f"must be a number or empty, got {text!r}") from None
    if value != value or value in (float("inf"), float("-inf")):
        raise InvalidInput(field, f"must be finite, got {text!r}")
    return value


def _figure(kind: str, size: str, power: int, field: str) -> Primitive:
    parts = size.split()
    try:
        values = [float(p) for p in parts]
    except ValueError:
        raise InvalidInput(f"{field}.size", f"must be numbers, got {size!r}") from None
    want = 2 if kind == "curve" else 1
    if len(values) != want:
        shape = "RADIUS ANGLE" if kind == "curve" else "one number"
        raise InvalidInput(f"{field}.size", f"a {kind} takes {shape}, got {size!r}")
    try:
        if kind == "translate":
            return Translate(values[0], power=power)
        if kind == "rotate":
            return Rotate(values[0], power=power)
        return Curve(values[0], values[1], power=power)
    except ValueError as error:
        raise InvalidInput(f"{field}.size", str(error)) from None


def _row(cells: dict[str, str], field: str) -> Measurement:
    kind = cells["figure"].strip()
    if kind not in ("translate", "rotate", "curve"):
        raise InvalidInput(f"{field}.figure", f"must be translate, rotate or curve, got {kind!r}")
    power_text = cells["power"].strip()
    if not power_text.isdigit():
        raise InvalidInput(f"{field}.power", f"must be a non-negative integer, got {power_text!r}")
    figure = _figure(kind, cells["size"], int(power_text), field)
    controller = cells["controller"].strip()
    if controller not in _SOFTWARE:
        raise InvalidInput(
            f"{field}.controller", f"must be one of {', '.join(_SOFTWARE)}, got {controller!r}"
        )
    if controller == "rotation-navigator" and kind == "curve":
        raise InvalidInput(f"{field}.controller", "rotation-navigator drives translate and rotate only")
    stop = cells["stop"].strip()
    if stop not in get_args(StopRule):
        raise InvalidInput(f"{field}.stop", f"must be one of {', '.join(get_args(StopRule))}, got {stop!r}")
    runs_text = cells["runs"].strip()
    if not runs_text.isdigit() or int(runs_text) < 1:
        raise InvalidInput(f"{field}.runs", f"must be a positive integer, got {runs_text!r}")
    m = tuple(_number(cells[f"m_{q}"], f"{field}.m_{q}") for q in POSE)
    b = tuple(_number(cells[f"b_{q}"], f"{field}.b_{q}") for q in POSE)
    return Measurement(figure, controller, stop, m, b, int(runs_text))  # type: ignore[arg-type]


def parse_table(text: str, source: str = "measurements") -> list[Measurement]:
    """The rows of a measurement table; a bad cell fails naming `source:line.column`."""
    numbered = [(i, line) for i, line in enumerate(text.splitlines(), 1) if not line.lstrip().startswith("#")]
    numbered = [(i, line) for i, line in numbered if line.strip()]
    if not numbered:
        raise InvalidInput(source, "has no header line")
    rows = list(csv.reader(line for _, line in numbered))
    header = [h.strip() for h in rows[0]]
    if tuple(header) != COLUMNS:
        raise InvalidInput(f"{source}:{numbered[0][0]}", f"the header must be {','.join(COLUMNS)}")
    out = []
    for (line, _), cells in zip(numbered[1:], rows[1:], strict=True):
        field = f"{source}:{line}"
        if len(cells) != len(COLUMNS):
            raise InvalidInput(field, f"must have {len(COLUMNS)} columns, got {len(cells)}")
        out.append(_row(dict(zip(COLUMNS, cells, strict=True)), field))
    if not out:
        raise InvalidInput(source, "has no rows")
    return out


def read_table(name_or_path: str) -> list[Measurement]:
    """A shipped table by name (`table_4_1` .. `table_4_5`) or a user's CSV file by path."""
    if name_or_path in SHIPPED:
        return parse_table((_DATA / f"{name_or_path}.csv").read_text(encoding="utf-8"), name_or_path)
    path = Path(name_or_path)
    try:
        text = path.read_text(encoding="utf-8")
    except OSError as error:
        raise InvalidInput(
            "measurements", f"no shipped table or readable file {name_or_path!r} ({error.strerror})"
        ) from None
    return parse_table(text, str(path))


def read_tables(names: list[str]) -> list[Measurement]:
    """Several tables in order; `seed` stands for the 2006 report's tables 4.1-4.4."""
    expanded = [t for n in names for t in (SEED_TABLES if n == "seed" else (n,))]
    return [row for name in expanded for row in read_table(name)]
