"""`lejon demo`: the embedded daemon and a client driving the closed test course (`course`).

The client subscribes to the events, the reports and the simulator's ground truth (`rcx/truth`)
before it submits, then prints one line per event, a table of commanded vs odometric vs true end
pose per figure, and plots both tracks to a PNG.

The true end pose of a figure is the truth where the robot came to rest (`truth.rest_seq`).
"""

from __future__ import annotations

import asyncio
import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path

from lejon_bus.client import LejonClient
from lejon_bus.figures import Primitive, compose, target_pose
from lejon_bus.navigation import commanded_legs, path_target_poses
from lejon_bus.net import free_endpoint
from lejon_bus.session import BusOptions
from schemas.common import Pose
from schemas.drive import MotionEvent
from schemas.figures import Curve, Figure, Goto, Rotate, Translate
from schemas.profile import ControllerName
from services.daemon import running_services
from services.harness.course import COURSE
from services.harness.truth import TruthRecorder, rest_seq
from services.rcx_sim.service import Mode

COURSE_ID = "demo-course"
TRUTH_WAIT_S = 2.0


class DemoFailed(RuntimeError):
    """The daemon's services stopped before the course ended."""


@dataclass(frozen=True)
class Row:
    """One figure of the course: how it ended and its three end poses (global, cm and degrees)."""

    index: int
    figure: Figure
    end: str
    """The terminal event's kind: finished, cancelled or failed."""
    commanded: Pose
    odometric: Pose
    true: Pose | None
    """None when the simulator's truth of that sample did not arrive."""

    @property
    def odometry_error_cm(self) -> float | None:
        """|odometric − true| in the plane: how far the robot is from where it believes it is."""
        if self.true is None:
            return None
        return math.hypot(self.odometric.x_cm - self.true.x_cm, self.odometric.y_cm - self.true.y_cm)


@dataclass
class DemoRun:
    rows: list[Row]
    events: list[MotionEvent] = field(default_factory=list)
    truth_track: list[Pose] = field(default_factory=list)
    odometry_track: list[Pose] = field(default_factory=list)


async def run_demo(
    *,
    robot: str = "didi",
    profile: str = "didi",
    lockstep: bool = False,
    seed: int = 0,
    controller: ControllerName | None = None,
    course: Sequence[Figure] = COURSE,
    on_event: Callable[[MotionEvent], None] = lambda event: None,
    timeout: float = 300.0,
) -> DemoRun:
    """Start the daemon, drive the course as a client over the bus, and collect what it saw."""
    endpoint = free_endpoint()
    mode: Mode = "lockstep" if lockstep else "realtime"
    daemon_bus = BusOptions.for_daemon(listen=(endpoint,))
    run = DemoRun(rows=[])
    async with (
        running_services(
            robot, profile, mode=mode, seed=seed, bus=daemon_bus, controller=controller
        ) as daemon,
        LejonClient(robot, BusOptions.for_client(connect=(endpoint,))) as client,
        TruthRecorder(client, run.truth_track.append) as truth,
    ):
        reports = client.reports()

        async def follow_reports() -> None:
            async for report in reports:
                run.odometry_track.append(report.global_pose)

        followers = [client.bus.spawn(follow_reports(), "demo reports")]

        async def drive() -> list[MotionEvent]:
            handle = await client.submit(list(course), COURSE_ID)
            async for event in handle.stream(timeout=timeout):
                run.events.append(event)
                on_event(event)
            ends = await handle.finished(timeout=timeout)
            # the table shows what is missing instead of hanging
            await truth.wait_for([seq for e in ends if (seq := rest_seq(e)) is not None], TRUTH_WAIT_S)
            return ends

        driving, failing = asyncio.ensure_future(drive()), asyncio.ensure_future(daemon.failed())
        try:
            await asyncio.wait({driving, failing}, return_when=asyncio.FIRST_COMPLETED)
            if not driving.done():  # a service died (e.g. a lockstep timeout): say so, do not hang
                raise DemoFailed(f"the embedded daemon failed: {failing.result()!r}")
            ends = driving.result()
        finally:
            for task in (driving, failing, *followers):
                task.cancel()
    run.rows = rows_of(course, ends, truth.poses)
    return run


def rows_of(course: Sequence[Figure], ends: Sequence[MotionEvent], truth: dict[int, Pose]) -> list[Row]:
    """The table's rows: the commanded target (tables 1.3–1.5, composed), odometry and truth."""
    commanded = path_target_poses(course)
    return [
        Row(
            end.figure_index,
            course[end.figure_index],
            end.kind,
            commanded[end.figure_index],
            end.global_pose,
            None if (seq := rest_seq(end)) is None else truth.get(seq),
        )
        for end in ends
    ]


def figure_label(figure: Figure) -> str:
    power = "" if figure.power is None else f" P{figure.power}"
    if isinstance(figure, Translate):
        return f"translate {figure.distance_cm:g}{power}"
    if isinstance(figure, Rotate):
        return f"rotate {figure.angle_deg:g}{power}"
    if isinstance(figure, Goto):
        theta = "" if figure.theta_deg is None else f" {figure.theta_deg:g}"
        return f"goto {figure.x_cm:g} {figure.y_cm:g}{theta}{power}"
    return f"curve {figure.radius_cm:g} {figure.angle_deg:g}{power}"


def _pose_cells(pose: Pose | None) -> str:
    if pose is None:
        return f"{'—':>8} {'—':>8} {'—':>7}"
    x, y, theta = (round(v, 2) + 0.0 for v in (pose.x_cm, pose.y_cm, pose.theta_deg))  # no "-0.00"
    return f"{x:8.2f} {y:8.2f} {theta:7.1f}"


def table(rows: Sequence[Row]) -> str:
    """Commanded vs odometric vs true end pose of every figure (global x, y in cm, θ in degrees)."""
    poses = "  ".join(f"{name:^25}" for name in ("commanded", "odometric", "true"))
    units = "  ".join([f"{'x':>8} {'y':>8} {'θ':>7}"] * 3)
    lines = [
        f"{'#':>2}  {'figure':<16} {'end':<9}  {poses}  {'|odo−true|':>10}",
        f"{'':>2}  {'':<16} {'':<9}  {units}  {'cm':>10}",
    ]
    for row in rows:
        error = "—" if row.odometry_error_cm is None else f"{row.odometry_error_cm:.2f}"
        cells = "  ".join(_pose_cells(p) for p in (row.commanded, row.odometric, row.true))
        lines.append(f"{row.index:>2}  {figure_label(row.figure):<16} {row.end:<9}  {cells}  {error:>10}")
    return "\n".join(lines)


def closure(rows: Sequence[Row]) -> str:
    """How far from the start the closed course ends, truly and by odometry."""
    if not rows:
        return "no figure ended"
    last = rows[-1]
    odo = math.hypot(last.odometric.x_cm, last.odometric.y_cm)
    text = f"closure: odometry ends {odo:.2f} cm from the start"
    if last.true is not None:
        true = math.hypot(last.true.x_cm, last.true.y_cm)
        text += f", the robot truly {true:.2f} cm (heading {last.true.theta_deg - 360.0:+.1f}° off)"
    return text


def ideal_track(course: Sequence[Figure], steps: int = 24) -> list[Pose]:
    """The commanded course as a polyline: each figure cut into parts, each part's target composed."""
    track = [Pose()]
    for one in (one for legs in commanded_legs(course) for one in legs):
        figure = one.figure
        for k in range(1, steps + 1):
            f = k / steps
            if isinstance(figure, Translate):
                part: Primitive = Translate(figure.distance_cm * f)
            elif isinstance(figure, Rotate):
                part = Rotate(figure.angle_deg * f)
            else:
                part = Curve(figure.radius_cm, figure.angle_deg * f)
            track.append(compose(one.start, target_pose(part)))
    return track


def plot(run: DemoRun, course: Sequence[Figure], out: Path) -> Path:
    """The true and the odometric track, and the commanded corners, to a PNG (matplotlib, Agg)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(7.0, 6.0), dpi=110)
    try:
        ideal = ideal_track(course)
        ax.plot(
            [p.x_cm for p in ideal],
            [p.y_cm for p in ideal],
            "-",
            color="0.8",
            lw=6.0,
            label="commanded course",
        )
        targets = [Pose(), *path_target_poses(course)]
        ax.plot(
            [p.x_cm for p in targets],
            [p.y_cm for p in targets],
            "o",
            color="0.6",
            label="commanded end poses",
        )
        ax.plot(
            [p.x_cm for p in run.truth_track],
            [p.y_cm for p in run.truth_track],
            "-",
            lw=2.0,
            label="true track",
        )
        odometry = [Pose(), *run.odometry_track]
        ax.plot([p.x_cm for p in odometry], [p.y_cm for p in odometry], "--", lw=1.5, label="odometric track")
        ax.set_aspect("equal", adjustable="datalim")
        ax.set_xlabel("x [cm]")
        ax.set_ylabel("y [cm]")
        ax.set_title("lejON test course (2006 report, 4.3): true vs odometric track")
        ax.grid(True, alpha=0.3)
        ax.legend(loc="best")
        out.parent.mkdir(parents=True, exist_ok=True)
        fig.savefig(out, format="png")
    finally:
        plt.close(fig)
    return out
