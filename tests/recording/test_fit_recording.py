"""`lejon fit --recording`: a simulated robot with altered `[sim]` parameters is recorded driving
figures over the bus; the ticks-over-time fit, started from the unaltered profile, recovers the
parameters, and the fitted profile predicts a recording it was not fitted on."""

from __future__ import annotations

from pathlib import Path

import msgspec
import pytest
from recorded import Run, caught_up, drive, recording

from lejon_bus.errors import InvalidInput
from lejon_bus.net import free_endpoint
from lejon_bus.profile import load_profile
from lejon_bus.session import BusOptions
from schemas.drive import MotionEvent
from schemas.figures import Curve, Figure, Rotate, Translate
from schemas.profile import DriveParameters
from services.calibration.trace_fit import figure_poses, fit, loss, prediction, traces, with_sim
from services.cli.main import main
from services.daemon import RobotOptions, running_fleet
from services.recording.read import Recorded, Recording, read_recording

DIDI = load_profile("didi")
ALTERED = {"battery": 0.9, "motor_lag_ms": 200.0}  # DIDI's: 0.987, 305.1
FIT_ON: list[Figure] = [Translate(150.0, power=7), Rotate(180.0, power=5), Translate(100.0, power=3)]
CHECK_ON: list[Figure] = [Curve(40.0, 120.0, power=6), Translate(-60.0, power=4), Rotate(-90.0, power=7)]


async def _record(tmp_path: Path, name: str, profile: DriveParameters, path: list[Figure]) -> Path:
    out = tmp_path / f"{name}.mcap"
    endpoint = free_endpoint()
    options = RobotOptions(profile=profile, mode="lockstep", noise=False)
    async with running_fleet(["didi"], options, 0, BusOptions.for_daemon(listen=(endpoint,))):
        run = Run()
        async with recording(endpoint, ["didi"], out) as recorder:
            await drive(endpoint, ["didi"], path, run)
            await recorder.until(caught_up(run.seen), timeout=10.0)
    return out


@pytest.mark.asyncio
async def test_that_the_fit_recovers_altered_parameters_and_predicts_an_unseen_run(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    robot = with_sim(DIDI, ALTERED)
    fit_on = await _record(tmp_path, "fit", robot, FIT_ON)
    check_on = await _record(tmp_path, "check", robot, CHECK_ON)
    recorded = traces(read_recording(fit_on))
    assert len(recorded) == 1 and len(recorded[0].commands) > 50
    assert loss(robot, recorded) == 0.0  # the simulator replays the recorded commands bit for bit
    result = fit(DIDI, recorded)
    assert result.start_loss > 10.0
    assert result.best["battery"] == pytest.approx(0.9, abs=0.01)
    assert result.best["motor_lag_ms"] == pytest.approx(200.0, abs=15.0)
    unseen = traces(read_recording(check_on))[0]
    before, after = prediction(DIDI, unseen), prediction(with_sim(DIDI, result.best), unseen)
    assert after.rms_ticks < 0.5 * before.rms_ticks
    assert max(abs(v) for v in after.end_ticks) <= 1.0 < max(abs(v) for v in before.end_ticks)
    # per figure: the recorded odometric end is the drive-model's; the fitted prediction is on it
    finished = [m for m in read_recording(check_on).bus() if m.key.endswith("/drive/event/finished")]
    assert [f.span.last for f in figure_poses(DIDI, unseen)] == [
        msgspec.json.decode(m.payload, type=MotionEvent).seq for m in finished
    ]
    start, fitted = figure_poses(DIDI, unseen), figure_poses(with_sim(DIDI, result.best), unseen)
    for f, m in zip(fitted, finished, strict=True):
        end = msgspec.json.decode(m.payload, type=MotionEvent).global_pose
        assert (f.recorded.x_cm, f.recorded.y_cm) == pytest.approx((end.x_cm, end.y_cm), abs=1e-9)
        assert f.truth is not None and f.truth_cm is not None and f.truth_cm < 1.0  # odometry's own error
    assert len(fitted) == 3 and max(f.position_cm for f in fitted) < 0.5
    assert max(abs(f.heading_deg) for f in fitted) < 1.0  # DIDI turning: 4.5° a tick
    assert max(f.position_cm for f in start) > 3.0 and max(abs(f.heading_deg) for f in start) >= 4.5

    out = tmp_path / "fitted.toml"
    args = ["fit", "--recording", str(fit_on), "--validate", str(check_on), "--out", str(out)]
    assert main(args) == 0
    text = capsys.readouterr().out
    assert "| battery |" in text and "| motor_lag_ms |" in text and "check.mcap" in text
    assert "| check.mcap | didi | cmd-1/2 | finished |" in text
    assert "not fitted on, the end pose of each of its 3 figures is predicted within 0.0 cm" in text
    fitted = load_profile(str(out))
    assert fitted.sim.battery == pytest.approx(0.9, abs=0.01)


def test_that_a_recording_not_from_power_on_is_refused() -> None:
    assert traces(Recording()) == []
    command = b'{"seq":5,"motors":[{"mode":"float","power":0},{"mode":"float","power":0}],"idle":true}'
    late = Recording(messages=[Recorded("lejon/didi/rcx/motors", command, 0, 0, "motor-command")])
    with pytest.raises(InvalidInput, match="power-on"):
        traces(late)
    with pytest.raises(InvalidInput, match="recording"):
        fit(DIDI, [])
