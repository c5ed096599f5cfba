"""JSON Schema of every wire message, written to `schemas/json/` for clients in other languages."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import msgspec

from schemas import clients, drive, estop, figures, profile, rcx, steer

JSON_DIR = Path(__file__).parent / "json"

MESSAGES: dict[str, Any] = {
    "figure": figures.Figure,
    "figure-path": figures.FigurePath,
    "submit-path": drive.SubmitPath,
    "submit-reply": drive.SubmitReply,
    "control-request": drive.ControlRequest,
    "control-reply": drive.ControlReply,
    "drive-state": drive.DriveState,
    "state-request": drive.StateRequest,
    "status-request": drive.StatusRequest,
    "status-reply": drive.StatusReply,
    "motion-report": drive.MotionReport,
    "motion-event": drive.MotionEvent,
    "lease-request": clients.LeaseRequest,
    "lease-reply": drive.LeaseReply,
    "lease-event": clients.LeaseEvent,
    "estop-check-in": estop.EStopCheckIn,
    "estop-resume": estop.EStopResume,
    "estop-event": estop.EStopEvent,
    "steer-command": steer.SteerCommand,
    "steer-odometry": steer.SteerOdometry,
    "steering-finished": steer.SteeringFinished,
    "sensor-sample": rcx.SensorSample,
    "motor-command": rcx.MotorCommand,
    "truth-pose": rcx.TruthPose,
    "rcx-event": rcx.RcxEvent,
    "rcx-fault": rcx.RcxFault,
    "profile": profile.DriveParameters,
}
"""File stem → the type of the message (a Struct or a tagged union of Structs)."""


def render() -> dict[str, str]:
    """File name → the JSON text of that message's schema, exactly as committed."""
    out = {}
    for name, kind in MESSAGES.items():
        schema = msgspec.json.schema(kind)
        schema["$schema"] = "https://json-schema.org/draft/2020-12/schema"
        schema["title"] = name
        out[f"{name}.schema.json"] = json.dumps(schema, indent=2, sort_keys=True) + "\n"
    return out


def export(directory: Path = JSON_DIR) -> list[Path]:
    """Write every schema file (and remove stale ones); returns the files written."""
    directory.mkdir(parents=True, exist_ok=True)
    files = render()
    for stale in directory.glob("*.schema.json"):
        if stale.name not in files:
            stale.unlink()
    written = []
    for name, text in files.items():
        path = directory / name
        path.write_text(text, encoding="utf-8")
        written.append(path)
    return written
