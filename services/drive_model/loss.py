"""Stop on loss: what the drive-model does when the steerer vanishes (or hangs) mid-figure.

The steerer's liveliness token goes within milliseconds of a crash, and the drive-model tells the
RCX itself to brake at once (the RCX's deadman, `DEADMAN_TIME_BASES`, brakes only on a time base
without any command: a hung steerer's last one may still come, a lockstep RCX has none). A realtime
RCX applies the latest command at its next step, whatever its seq, so the robot drives at most
one more time base before it brakes; the odometry of that time base (and of the braking) never
reaches anyone, so the global pose is marked uncertain by `loss_bound_cm` until `coast.py` has
counted those ticks from the RCX's samples.
"""

from __future__ import annotations

from lejon_bus.kinematics import Constants
from schemas.profile import DriveParameters
from schemas.rcx import MotorCommand, MotorOutput

LOSS_TIME_BASES = 2
"""The bound counts this many time bases at the profile's top speed: the one before the stop
takes effect and the braking (DIDI brakes within about 3 ticks, the 2006 report's 4.2.2)."""


def brake(seq: int) -> MotorCommand:
    """Both motors braked, for the last sample seen. Not `idle`: an idle command tells a lockstep
    RCX that no figure runs, and it would wait for the next without its timeout. Braked, it
    steps a time base when the command is for the sample it waits on and then, with no steerer
    to answer, fails loudly by its lockstep timeout, whichever sample the drive-model saw last."""
    stop = MotorOutput("stop")
    return MotorCommand(seq, (stop, stop))


def loss_bound_cm(profile: DriveParameters) -> float:
    """How far the robot can drive after the last odometry it sent: DIDI 2 × 6 ticks = 9.9 cm."""
    return LOSS_TIME_BASES * profile.max_ticks_per_time_base / Constants.of(profile).tpc
