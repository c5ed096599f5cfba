"""How the commands print poses, figures, the drive-model's state and the motion events and reports."""

from __future__ import annotations

import json

import msgspec

from schemas.common import Pose
from schemas.drive import DriveState, MotionEvent, MotionReport
from schemas.figures import Figure


def pose_text(pose: Pose) -> str:
    return f"x {pose.x_cm:8.2f} cm  y {pose.y_cm:8.2f} cm  θ {pose.theta_deg:8.2f}°"


def figure_text(figure: Figure) -> str:
    fields = msgspec.to_builtins(figure)
    kind = fields.pop("type")
    return f"{kind}({', '.join(f'{k}={v:g}' for k, v in fields.items() if v is not None)})"


def state_text(state: DriveState) -> str:
    alive = {"steerer": state.steerer_alive, "rcx": state.rcx_alive}
    presence = ", ".join(f"{name} {'alive' if up else 'absent'}" for name, up in alive.items())
    lines = [f"state    {state.state}  ({presence})"]
    if state.current is not None:
        current = state.current
        lines.append(f"current  {current.command_id} #{current.figure_index} {figure_text(current.figure)}")
    if state.queued_paths:
        last = state.queue_offset + len(state.queue)
        lines.append(
            f"queue    {state.queued_paths} paths, {state.queued_figures} figures waiting "
            f"(limit {state.queue_limit}); paths {state.queue_offset + 1}-{last} listed"
        )
    for path in state.queue:
        more = f", ... ({path.figure_count} figures)" if path.figure_count > len(path.figures) else ""
        lines.append(f"queued   {path.command_id}: {', '.join(figure_text(f) for f in path.figures)}{more}")
    doubt = ""
    if state.pose_uncertain:
        bound = f" by up to {state.pose_uncertainty_cm:.1f} cm" if state.pose_uncertainty_cm else ""
        doubt = f"  uncertain{bound} (reset-pose once measured)"
    lines.append(f"pose     {pose_text(state.pose)}  (local {pose_text(state.local_pose)}){doubt}")
    return "\n".join(lines)


def event_line(message: MotionEvent | MotionReport, as_json: bool) -> str:
    """One line per event or report; JSON lines carry `kind` (`report` for reports)."""
    if as_json:
        data = msgspec.to_builtins(message)
        if isinstance(message, MotionReport):
            data = {"kind": "report", **data}
        return json.dumps(data)
    if isinstance(message, MotionReport):
        m = message
        return (
            f"report    {m.command_id} #{m.figure_index} t{m.time_base:<4} {m.state:6} "
            f"global {pose_text(m.global_pose)}  lateral {m.lateral_error_cm:+.2f} cm"
        )
    reason = f"  ({message.reason})" if message.reason else ""
    return (
        f"{message.kind:9} {message.command_id} #{message.figure_index}  "
        f"local {pose_text(message.pose)}  global {pose_text(message.global_pose)}{reason}"
    )
