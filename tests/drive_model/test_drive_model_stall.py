"""The stall rule (services/drive_model/stall.py): wheels still for a second while driven."""

from __future__ import annotations

from lejon_bus.profile import load_profile
from schemas.common import Pose, WheelPair
from schemas.steer import SteerOdometry
from services.drive_model.stall import StallWatch

DIDI = load_profile("didi")  # 100 ms time base: 10 still time bases are a stall


def odo(tb: int, left: int, right: int, figure: int = 0) -> SteerOdometry:
    return SteerOdometry(seq=tb, command_id="s", figure_index=figure, time_base=tb, pose=Pose(),
                         ticks=WheelPair(left, right), drift_error=0.0)  # fmt: skip


def test_ten_still_time_bases_while_driven_are_a_stall_said_once_per_ten() -> None:
    watch = StallWatch(DIDI)
    assert watch.limit == 10
    said = [tb for tb in range(0, 31) if watch.stalled(odo(tb, 7, 7 if tb < 3 else 8))]
    assert said == [13, 23]  # still from time base 3 on


def test_a_moving_wheel_or_a_new_figure_restarts_the_count() -> None:
    watch = StallWatch(DIDI)
    assert not any(watch.stalled(odo(tb, tb // 9, 0)) for tb in range(40))  # the left creeps on
    assert not any(watch.stalled(odo(tb, 0, 0, figure=tb // 9)) for tb in range(40))


def test_a_pause_stands_the_wheels_on_purpose_and_a_resume_counts_anew() -> None:
    watch = StallWatch(DIDI)
    assert not any(watch.stalled(odo(tb, 5, 5), driven=False) for tb in range(50))  # paused 5 s
    said = [tb for tb in range(50, 65) if watch.stalled(odo(tb, 5, 5))]  # resumed, held
    assert said == [59]  # ten still time bases after the resume, not at once
