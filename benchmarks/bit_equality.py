"""The results of many runs, saved to compare two versions of the code to the bit (asserts nothing).

    .venv/bin/python benchmarks/bit_equality.py save /tmp/before.npz       # with one version
    .venv/bin/python benchmarks/bit_equality.py save /tmp/after.npz        # with the other
    .venv/bin/python benchmarks/bit_equality.py compare /tmp/before.npz /tmp/after.npz

    mkdir -p /tmp/main && git archive main | tar -x -C /tmp/main          # main's code, beside
    PYTHONPATH=/tmp/main .venv/bin/python benchmarks/bit_equality.py save /tmp/before.npz

A speed-up must leave the simulation's numbers as they are: end poses (truth and odometry),
ticks, steps, MoveMentor's corrections and `within` of DIDI, HILDE, NXT and didi2006, both stop
rules, every controller, with and without noise, one figure per robot (`simulate_batch`), paths
with goto legs in both frames (`simulate_paths`, tracks included), one robot (`simulate`) and the
bench's own batch of 3,000 robots and threaded batches of mixed figures. The arrays are written
to an .npz file (outside the repository: they are a few MB); `compare` names every array that
differs. A run that raises (e.g. a controller that cannot drive a figure) is kept as its error.
"""

from __future__ import annotations

import sys
from collections.abc import Callable
from typing import Any

import msgspec
import numpy as np

from lejon_bus.profile import load_profile
from schemas.common import Pose
from schemas.figures import Curve, Figure, Goto, Rotate, Translate
from schemas.profile import ControllerName, DriveParameters
from services.harness import batch as harness_batch
from services.harness import lockstep

FIGURES: list[Figure] = [
    Translate(100.0, power=7),
    Translate(-50.0, power=3),
    Rotate(90.0, power=7),
    Rotate(-180.0, power=4),
    Curve(30.0, 90.0, power=7),
    Curve(40.0, -45.0, power=5),
    Translate(7.0, power=1),
    Rotate(5.0, power=2),
]
PATHS: list[list[Figure]] = [
    [Translate(60.0), Rotate(-90.0), Translate(30.0)],
    [Goto(40.0, 30.0, 90.0), Curve(25.0, 120.0, power=6), Goto(0.0, 0.0, 0.0)],
    [Rotate(45.0, power=5), Translate(20.0, power=2, correct=False), Goto(-20.0, 10.0)],
    [Curve(35.0, -90.0), Translate(15.0, correct=True), Rotate(180.0)],
]
CONTROLLERS: tuple[ControllerName, ...] = ("lejon", "lejon2006", "open-loop", "ppt1")
PROFILES = ("didi", "hilde", "nxt", "didi2006")


def _poses(poses: list[Pose]) -> np.ndarray:
    return np.array([[p.x_cm, p.y_cm, p.theta_deg] for p in poses], dtype=np.float64).reshape(-1, 3)


def _for(profile: DriveParameters, figures: list[Figure]) -> list[Figure]:
    """The figures at levels the profile drives: NXT's 0..100 levels below 9 do not move it."""
    if profile.power_max <= 7:
        return figures
    return [f if f.power is None else msgspec.structs.replace(f, power=20 + 10 * f.power) for f in figures]


def _guarded(
    out: dict[str, np.ndarray],
    key: str,
    convert: Callable[[Any], dict[str, np.ndarray]],
    run: Callable[..., Any],
    *args: Any,
    **kwargs: Any,
) -> None:
    """out[key-name] = convert(run(*args, **kwargs)), or its error: a run that cannot be driven
    (a controller that cannot move a figure) is a result too."""
    try:
        arrays = convert(run(*args, **kwargs))
    except Exception as error:
        out[f"{key}-error"] = np.array(f"{type(error).__name__}: {error}")
        return
    for name, array in arrays.items():
        out[f"{key}-{name}"] = array


def _batch(result: harness_batch.BatchResult) -> dict[str, np.ndarray]:
    return {name: getattr(result, name) for name in harness_batch.BatchResult.__dataclass_fields__}


def _paths(runs: harness_batch.PathRuns) -> dict[str, np.ndarray]:
    out: dict[str, np.ndarray] = {}
    for name in ("target", "truth", "odometry"):
        out[name] = np.concatenate([_poses(r) for r in getattr(runs, name)])
    out["ticks"] = np.array([[t.left, t.right] for r in runs.ticks for t in r], dtype=np.int64)
    out["lengths"] = np.array([len(r) for r in runs.truth], dtype=np.int64)
    for name in ("steps", "corrections", "within"):
        out[name] = np.array([v for r in getattr(runs, name) for v in r])
    for i, track in runs.truth_track.items():
        out[f"truth-track-{i}"] = _poses(track)
    for i, track in runs.odometry_track.items():
        out[f"odometry-track-{i}"] = _poses(track)
    return out


def _single(result: lockstep.SimulationResult) -> dict[str, np.ndarray]:
    rows = [
        [getattr(f.truth, a) for a in ("x_cm", "y_cm", "theta_deg")]
        + [getattr(f.odometry, a) for a in ("x_cm", "y_cm", "theta_deg")]
        + [f.ticks.left, f.ticks.right, f.steps, f.corrections]
        for f in result.figures
    ]
    end = [result.truth.x_cm, result.truth.y_cm, result.truth.theta_deg]
    end += [result.odometry.x_cm, result.odometry.y_cm, result.odometry.theta_deg, result.steps]
    return {"figures": np.array(rows, dtype=np.float64), "end": np.array(end, dtype=np.float64)}


def save(path: str) -> None:
    out: dict[str, np.ndarray] = {}
    batch, paths, single = harness_batch.simulate_batch, harness_batch.simulate_paths, lockstep.simulate
    for name in PROFILES:
        profile = load_profile(name)
        for stop in ("tick", "sample"):
            p = msgspec.structs.replace(profile, stop=stop)
            figures = _for(p, FIGURES) * 3
            seeds = list(range(len(figures)))
            for controller in CONTROLLERS:
                for noise in (True, False):
                    key = f"batch-{name}-{stop}-{controller}-{noise}"
                    _guarded(out, key, _batch, batch, p, figures, seeds, controller=controller, noise=noise)
                    for correct in (True, False):
                        _guarded(
                            out, f"{key}-correct-{correct}", _batch, batch, p, figures[:8], seeds[:8],
                            controller=controller, noise=noise, correct=correct,
                        )  # fmt: skip
        for frame in ("path", "figure"):
            for controller in CONTROLLERS[:2]:
                driven = [_for(profile, path) for path in PATHS] * 6
                seeds = list(range(100, 100 + len(driven)))
                _guarded(
                    out, f"paths-{name}-{frame}-{controller}", _paths, paths, profile, driven, seeds,
                    controller=controller, frame=frame, track=(0, 5, 23),
                )  # fmt: skip
        long = _for(profile, PATHS[1] + PATHS[0] + PATHS[2])
        for seed in (7, 8):
            _guarded(out, f"single-{name}-{seed}", _single, single, profile, long, seed=seed)
        figure = _for(profile, PATHS[3])
        _guarded(out, f"single-{name}-figure", _single, single, profile, figure, seed=3, frame="figure")
    didi = load_profile("didi")
    bench = [Translate(400.0, power=5)] * 3000
    _guarded(out, "bench-3000", _batch, batch, didi, bench, list(range(3000)))
    mixed = FIGURES * 150
    for controller in CONTROLLERS[:2]:
        _guarded(
            out,
            f"mixed-{controller}",
            _batch,
            batch,
            didi,
            mixed,
            list(range(len(mixed))),
            controller=controller,
        )
    driven = PATHS * 200
    _guarded(out, "paths-800", _paths, paths, didi, driven, list(range(len(driven))))
    np.savez_compressed(path, allow_pickle=False, **out)
    errors = [k for k in out if k.endswith("-error")]
    print(f"{len(out)} arrays to {path} ({len(errors)} runs raised)")


def compare(before: str, after: str) -> int:
    a, b = np.load(before), np.load(after)
    missing = sorted(set(a.files) ^ set(b.files))
    differ = [k for k in sorted(set(a.files) & set(b.files)) if not np.array_equal(a[k], b[k])]
    print(f"{len(a.files)} vs {len(b.files)} arrays; only in one: {missing}; differ: {differ}")
    return 1 if missing or differ else 0


if __name__ == "__main__":
    if sys.argv[1:2] == ["save"] and len(sys.argv) == 3:
        save(sys.argv[2])
    elif sys.argv[1:2] == ["compare"] and len(sys.argv) == 4:
        sys.exit(compare(sys.argv[2], sys.argv[3]))
    else:
        sys.exit(__doc__)
