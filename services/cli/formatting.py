"""How the commands print poses, figures, the drive-model's state and the motion events and reports."""

from __future__ import annotations

import json

import msgspec

from schemas.common import Pose
from schemas.drive import DriveState, MotionEvent, MotionReport
from schemas.figures import Figure


def wrapped_deg(theta_deg: float) -> float:
    """A heading as a compass reads it, in (-180°, 180°]."""
    wrapped = (theta_deg + 180.0) % 360.0 - 180.0
    return 180.0 if wrapped == -180.0 else wrapped


def heading_text(theta_deg: float) -> str:
    """The wrapped heading; the whole turns of the unwrapped one beside it (as the page says)."""
    turns = int(theta_deg / 360.0)
    counted = f" ({turns:+d} turn{'s' if abs(turns) > 1 else ''})" if turns else ""
    return f"θ {wrapped_deg(theta_deg):8.2f}°{counted}"


def pose_text(pose: Pose) -> str:
    return f"x {pose.x_cm:8.2f} cm  y {pose.y_cm:8.2f} cm  {heading_text(pose.theta_deg)}"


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
        by = f"  by {current.client}" if current.client else ""
        lines.append(
            f"current  {current.command_id} #{current.figure_index} {figure_text(current.figure)}{by}"
        )
    if state.queued_paths:
        last = state.queue_offset + len(state.queue)
        lines.append(
            f"queue    {state.queued_paths} paths, {state.queued_figures} figures waiting "
            f"(limit {state.queue_limit}); paths {state.queue_offset + 1}-{last} listed"
        )
    for path in state.queue:
        more = f", ... ({path.figure_count} figures)" if path.figure_count > len(path.figures) else ""
        by = f"  by {path.client}" if path.client else ""
        lines.append(
            f"queued   {path.command_id}: {', '.join(figure_text(f) for f in path.figures)}{more}{by}"
        )
    doubt = ""
    if state.pose_uncertain:
        bound = f" by up to {state.pose_uncertainty_cm:.1f} cm" if state.pose_uncertainty_cm else ""
        doubt = f"  uncertain{bound} (reset-pose once measured)"
    lines.append(f"pose     {pose_text(state.pose)}  (local {pose_text(state.local_pose)}){doubt}")
    if state.lease is not None:
        lease = state.lease
        lines.append(
            f"lease    held by {lease.holder or 'an anonymous client'} until {lease.until} "
            f"({lease.expires_in_s:.1f} s more; on lapse: {lease.on_lapse})"
        )
    if state.stopped:
        held = f"held by {', '.join(state.estop)}" if state.estop else "released: a resume lets it move"
        lines.append(f"e-stop   STOPPED ({held})")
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
    by = f"  by {message.client}" if message.client else ""
    return (
        f"{message.kind:9} {message.command_id} #{message.figure_index}  "
        f"local {pose_text(message.pose)}  global {pose_text(message.global_pose)}{by}{reason}"
    )
