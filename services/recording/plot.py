"""`lejon eval --recording FILE --plot DIR`: `recording.png`, what a recording's Foxglove topics
draw, on paper: per robot the true track (`rcx/truth`, solid), the odometric track (`drive/report`,
dashed) and each figure's commanded target (a cross), in cm on the plane the robots start on."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import msgspec

from schemas.common import Pose
from schemas.rcx import TruthPose
from services.evaluation.plot import track_axes
from services.recording.evaluate import FigureEnd
from services.recording.read import Recording


class _Report(msgspec.Struct):
    global_pose: Pose


def tracks(recording: Recording) -> dict[str, tuple[list[Pose], list[Pose]]]:
    """Per robot: its true and its odometric poses, in file order."""
    out: dict[str, tuple[list[Pose], list[Pose]]] = {}
    for m in recording.bus():
        robot, suffix = m.key.split("/", 2)[1:]
        true, odometry = out.setdefault(robot, ([], []))
        if suffix == "rcx/truth":
            true.append(msgspec.json.decode(m.payload, type=TruthPose).pose)
        elif suffix == "drive/report" or suffix.startswith("drive/event/"):
            odometry.append(msgspec.json.decode(m.payload, type=_Report).global_pose)
    return out


def write_recording_plot(
    recording: Recording, ends: Sequence[FigureEnd], directory: Path, title: str
) -> Path:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    directory.mkdir(parents=True, exist_ok=True)
    out = directory / "recording.png"
    fig, ax = plt.subplots(figsize=(7, 6), dpi=110)
    try:
        for j, (robot, (true, odometry)) in enumerate(tracks(recording).items()):
            color = f"C{j}"
            if true:
                ax.plot(
                    [p.x_cm for p in true],
                    [p.y_cm for p in true],
                    "-",
                    color=color,
                    lw=1.4,
                    label=f"{robot} true",
                )
            if odometry:
                xs, ys = [p.x_cm for p in odometry], [p.y_cm for p in odometry]
                ax.plot(xs, ys, "--", color=color, lw=1.0, label=f"{robot} odometric")
            targets = [e.target for e in ends if e.robot == robot]
            if targets:
                ax.plot([t.x_cm for t in targets], [t.y_cm for t in targets], "x", color="C1", ms=8, mew=2)
        track_axes(ax, title)
        fig.tight_layout()
        fig.savefig(out, format="png")
    finally:
        plt.close(fig)
    return out
