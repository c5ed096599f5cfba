"""`lejon fit`: the simulated robot's `[sim]` parameters fitted to a measurement table."""

from __future__ import annotations

import argparse
import sys
import time
from collections.abc import Sequence
from pathlib import Path
from typing import TextIO, get_args

from lejon_bus.errors import InvalidInput
from lejon_bus.profile import parse_profile, profile_text
from services.calibration.fit import (
    BOUNDS,
    MAX_RUNS,
    Progress,
    Residual,
    Search,
    fit,
    parse_parameters,
    residuals,
    score,
    simulate_table,
    with_parameters,
)
from services.calibration.measurement_csv import SHIPPED, Measurement, read_tables
from services.calibration.profile_patch import patch_profile
from services.cli.common import ExitCode, Subparsers


def register(sub: Subparsers) -> None:
    p = sub.add_parser(
        "fit", help="fit the simulator's [sim] parameters to a measurement table or recordings"
    )
    p.add_argument("--profile", default="didi", metavar="NAME|PATH")
    p.add_argument(
        "--measurements",
        nargs="+",
        default=[],
        metavar="FILE",
        help=f"CSV tables (docs/reference/measurements.md), or shipped ones: {', '.join(SHIPPED)}, "
        "seed (= 4.1-4.4)",
    )
    p.add_argument(
        "--parameters",
        nargs="+",
        default=None,
        metavar="NAME[=LO:HI]",
        help="the [sim] parameters to fit (default: all of the physical ones with default bounds; with "
        "--recording: battery and motor_lag_ms)",
    )
    p.add_argument(
        "--recording",
        nargs="+",
        default=[],
        type=Path,
        metavar="FILE.mcap",
        help="fit to the wheel ticks over time of these recordings (`lejon record`) instead of a table",
    )
    p.add_argument(
        "--validate",
        nargs="+",
        default=[],
        type=Path,
        metavar="FILE.mcap",
        help="with --recording: recordings the fit does not see, to say how well it predicts",
    )
    p.add_argument(
        "--means-only",
        nargs="+",
        default=[],
        metavar="TABLE",
        help="tables (as given to --measurements) judged by their means over the power levels only",
    )
    p.add_argument("--runs", type=int, default=10, help="simulated runs (seeds 0..N-1) per cell, at least")
    p.add_argument(
        "--max-runs",
        type=int,
        default=MAX_RUNS,
        metavar="N",
        help="more runs for a cell whose robots scatter, up to N (= --runs: every cell --runs)",
    )
    p.add_argument("--budget", type=float, default=240.0, metavar="S", help="time budget in seconds")
    p.add_argument("--seed", type=int, default=0, help="the optimiser's random seed")
    p.add_argument(
        "--search",
        choices=get_args(Search),
        default="local",
        help="local: start near the profile's values (a refit); global: over the whole bounds",
    )
    p.add_argument("--out", type=Path, default=None, metavar="PROFILE.toml", help="write the fitted profile")
    p.set_defaults(func=_fit)


class Bar:
    """A progress line on stderr: share of the time budget, evaluations, generation, best loss."""

    def __init__(self, budget: float, stream: TextIO | None = None) -> None:
        self.budget, self.t0, self.shown = budget, time.monotonic(), 0.0
        self.stream = sys.stderr if stream is None else stream

    def __call__(self, p: Progress) -> None:
        now = time.monotonic() - self.t0
        if now - self.shown < 0.5 and p.evaluations > 1:
            return
        self.shown = now
        share = min(1.0, now / self.budget)
        bar = "#" * round(share * 30)
        self.stream.write(
            f"\rfit [{bar:<30}] {now:5.0f}/{self.budget:g} s  eval {p.evaluations}  "
            f"generation {p.generation}  loss {p.best_loss:.4f} "
        )
        self.stream.flush()

    def close(self) -> None:
        self.stream.write("\n")
        self.stream.flush()


def residual_table(rows: Sequence[Measurement], before: list[Residual], after: list[Residual]) -> list[str]:
    """Every measured value: the residual (simulated − measured) before and after the fit."""
    lines = [
        "| cell | value | measured | before | after | residual before | residual after |",
        "| --- | --- | --- | --- | --- | --- | --- |",
    ]
    for b, a in zip(before, after, strict=True):
        flag = "" if a.within else " ✗"
        lines.append(
            f"| {rows[b.row].label()} | {b.quantity} | {b.measured:g} | {b.simulated:.1f} "
            f"| {a.simulated:.1f} | {b.residual:+.1f} | {a.residual:+.1f}{flag} |"
        )
    return lines


def _fit(args: argparse.Namespace) -> int:
    if args.recording:
        return _fit_recording(args)
    if args.validate:
        raise InvalidInput("validate", "goes with --recording")
    if not args.measurements:
        raise InvalidInput("measurements", "give measurement tables (--measurements) or --recording")
    args.parameters = args.parameters or list(BOUNDS)
    if args.runs < 1:
        raise InvalidInput("runs", f"must be at least 1, got {args.runs}")
    if args.max_runs < args.runs:
        raise InvalidInput("max_runs", f"must be at least --runs ({args.runs}), got {args.max_runs}")
    if not args.budget > 0:
        raise InvalidInput("budget", f"must be a positive number of seconds, got {args.budget}")
    if args.seed < 0:
        raise InvalidInput("seed", f"must be a non-negative integer, got {args.seed}")
    text, source = profile_text(args.profile)
    profile = parse_profile(text, source)
    unknown = [t for t in args.means_only if t not in args.measurements]
    if unknown:
        raise InvalidInput("means_only", f"{unknown[0]!r} is not one of the --measurements tables")
    rows: list[Measurement] = []
    means_only: set[int] = set()
    for name in args.measurements:
        table = read_tables([name])
        if name in args.means_only:
            means_only.update(range(len(rows), len(rows) + len(table)))
        rows += table
    bounds = parse_parameters(args.parameters)
    deadline = time.monotonic() + args.budget
    bar = Bar(args.budget)
    t0 = time.monotonic()
    result = fit(
        profile,
        rows,
        bounds,
        runs=args.runs,
        max_runs=args.max_runs,
        means_only=means_only,
        seed=args.seed,
        out_of_time=lambda: time.monotonic() > deadline,
        progress=bar,
        search=args.search,
    )
    bar.close()
    elapsed = time.monotonic() - t0
    fitted = with_parameters(profile, result.best)
    before = residuals(rows, simulate_table(profile, rows, result.runs))  # the profile as it is
    after = residuals(rows, simulate_table(fitted, rows, result.runs))
    s0, s1 = score(rows, before, means_only), score(rows, after, means_only)
    runs = f"{min(result.runs)}"
    if min(result.runs) != max(result.runs):
        runs += f"-{max(result.runs)}"
    means = f" --means-only {' '.join(args.means_only)}" if args.means_only else ""
    print(
        f"`lejon fit --profile {args.profile} --measurements {' '.join(args.measurements)}{means}` — "
        f"{len(rows)} cells, {runs} runs per cell ({sum(result.runs)} robots), {args.search} search, "
        f"seed {args.seed}: {result.evaluations} evaluations, "
        f"{result.generations} generations in {elapsed:.0f} s "
        f"({'converged' if result.converged else 'stopped by the budget or the generations'})"
    )
    print()
    print("| parameter | bounds | before | after |")
    print("| --- | --- | --- | --- |")
    for name, (lo, hi) in bounds.items():
        own = getattr(profile.sim, name)
        clipped = "" if own == result.start[name] else f" (searched from {result.start[name]:.5g})"
        print(f"| {name} | {lo:g}..{hi:g} | {own:.5g}{clipped} | {result.best[name]:.5g} |")
    print()
    print(
        f"Loss {result.start_loss:.4f} → {result.best_loss:.4f}; cells with every value within ±3 cm / "
        f"±10° (a curve ±6 cm / ±12°): {s0.cells_within} → {s1.cells_within} of {s1.cells}; means over the "
        f"power levels within: {s0.groups_within} → {s1.groups_within} of {s1.groups}; values within: "
        f"{sum(r.within for r in before)} → {sum(r.within for r in after)} of {len(after)}."
    )
    print()
    print("\n".join(residual_table(rows, before, after)))
    if args.out is not None:
        _write_patched(args.out, text, result.best)
    return ExitCode.DONE


def _fit_recording(args: argparse.Namespace) -> int:
    from services.calibration.trace_fit import DEFAULT_PARAMS, figure_poses, fit, prediction, traces, with_sim
    from services.recording.read import read_recording

    if args.measurements:
        raise InvalidInput("measurements", "give either --measurements or --recording")
    text, source = profile_text(args.profile)
    profile = parse_profile(text, source)
    search = parse_parameters(args.parameters or list(DEFAULT_PARAMS))
    fitted_on = {path: traces(read_recording(path)) for path in args.recording}
    checked = {path: traces(read_recording(path)) for path in args.validate}
    t0 = time.monotonic()
    result = fit(profile, [t for ts in fitted_on.values() for t in ts], search, seed=args.seed)
    fitted = with_sim(profile, result.best)
    print(
        f"`lejon fit --profile {args.profile} --recording {' '.join(p.name for p in args.recording)}`: "
        f"{sum(len(t.commands) for ts in fitted_on.values() for t in ts)} time bases, "
        f"{result.evaluations} evaluations in {time.monotonic() - t0:.0f} s; "
        f"loss (mean square of the count errors) {result.start_loss:.3g} → {result.best_loss:.3g}"
    )
    print()
    print("| parameter | bounds | before | after |")
    print("| --- | --- | --- | --- |")
    for name, (lo, hi) in search.items():
        print(f"| {name} | {lo:g}..{hi:g} | {result.start[name]:.5g} | {result.best[name]:.5g} |")
    print()
    print("| recording | robot | fitted on | time bases | ticks per time base, RMS | end counts off (L/R) |")
    print("| --- | --- | --- | --- | --- | --- |")
    for group, seen in ((fitted_on, "yes"), (checked, "no")):
        for path, ts in group.items():
            for t in ts:
                a, b = prediction(profile, t), prediction(fitted, t)
                (al, ar), (bl, br) = a.end_ticks, b.end_ticks
                ends = f"{al:+.0f}/{ar:+.0f} → {bl:+.0f}/{br:+.0f}"
                rms = f"{a.rms_ticks:.2f} → {b.rms_ticks:.2f}"
                print(f"| {path.name} | {t.robot} | {seen} | {a.time_bases} | {rms} | {ends} |")
    print()
    print(
        "| recording | robot | figure | end | time bases | recorded end x, y cm, θ° | ticks off (L/R) "
        "| predicted end off cm, ° | against rcx/truth cm, ° |"
    )
    print("| --- | --- | --- | --- | --- | --- | --- | --- | --- |")
    judged: dict[bool, list[tuple[float, float]]] = {False: [], True: []}
    for path, t in [(p, t) for p, ts in (checked or fitted_on).items() for t in ts]:
        for was, now in zip(figure_poses(profile, t), figure_poses(fitted, t), strict=True):
            judged[False].append((was.position_cm, abs(was.heading_deg)))
            judged[True].append((now.position_cm, abs(now.heading_deg)))
            r, span = now.recorded, now.span
            ticks = f"{was.ticks[0]:+.0f}/{was.ticks[1]:+.0f} → {now.ticks[0]:+.0f}/{now.ticks[1]:+.0f}"
            off = f"{_off(was.position_cm, was.heading_deg)} → {_off(now.position_cm, now.heading_deg)}"
            truth = "—"
            if was.truth_cm is not None and was.truth_deg is not None:
                truth = f"{_off(was.truth_cm, was.truth_deg)} → {_off(now.truth_cm, now.truth_deg)}"
            print(
                f"| {path.name} | {t.robot} | {span.command_id}/{span.figure_index} | {span.kind} "
                f"| {span.last - span.first} | {r.x_cm:.1f}, {r.y_cm:.1f}, {r.theta_deg:.1f} | {ticks} "
                f"| {off} | {truth} |"
            )
    if judged[True]:
        print()
        print(_how_well(judged, "not fitted on" if checked else "fitted on (give --validate to judge it)"))
    if args.out is not None:
        _write_patched(args.out, text, result.best)
    return ExitCode.DONE


def _off(cm: float | None, deg: float | None) -> str:
    return "—" if cm is None or deg is None else f"{cm:.1f}/{deg:+.1f}"


def _how_well(judged: dict[bool, list[tuple[float, float]]], which: str) -> str:
    """The sentence that says how well the fit predicts each figure's end pose, before → after."""

    def said(errors: list[tuple[float, float]]) -> str:
        cm, deg = zip(*errors, strict=True)
        return (
            f"{max(cm):.1f} cm / {max(deg):.1f}° of the recorded odometry "
            f"(mean {sum(cm) / len(cm):.1f} cm / {sum(deg) / len(deg):.1f}°)"
        )

    return (
        f"On the recordings it was {which}, the end pose of each of its {len(judged[True])} figures "
        f"is predicted within {said(judged[True])}; before the fit within {said(judged[False])}."
    )


def _write_patched(out: Path, text: str, best: dict[str, float]) -> None:
    """The profile with its `[sim]` section set to the fitted values, to `--out`."""
    patched = patch_profile(text, "sim", best, str(out))
    try:
        out.write_text(patched, encoding="utf-8")
    except OSError as error:
        raise InvalidInput("out", f"cannot be written ({error.strerror})") from error
    print(f"\nwrote {out}", file=sys.stderr)
