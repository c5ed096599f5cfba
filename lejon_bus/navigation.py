"""Paths in their own frame, goto, and MoveMentor: what to steer next, from where the robot is.

The 2006 report's figures are relative to their start (1.3.3), so an error of one figure carries into
every later one: the closed course of `lejon demo` ended 48 cm from its start. Here a path is
relative to *its* start: figure k is steered to its commanded end pose, the composition of the
commanded figures 0..k from the path's start, from wherever the robot really is (`Leg.start`, the
odometric pose in the leg's commanded start frame). A path may keep the 2006 report's rule
(`frame = "figure"`): each figure then starts as if the robot were where it stopped.

A `goto` figure is planned from TRANSLATE, ROTATE and CURVE as the leJOS NXJ Navigator's goTo:
turn to face the target, drive to it, turn to the commanded heading (when one is given), each
leg from the commanded pose the previous one ends at.

MoveMentor (report 3.3.1): after a figure, while its odometric end pose is off the commanded one by
more than the tolerance (by default the quantisation limits q_s and q_θ, eq. 1.2.9–1.2.10),
small correction moves, at most `max_moves`. Pure: no I/O, no clock.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import msgspec

from lejon_bus.errors import InvalidInput
from lejon_bus.figures import ORIGIN, compose, plan, reference, relative, target_pose, wrap_deg
from lejon_bus.kinematics import Constants, per_profile
from lejon_bus.ranges import MIN_TICKS, Ranges, check_goto
from schemas.common import Pose
from schemas.figures import Curve, Figure, Frame, Goto, Rotate, Translate
from schemas.profile import DriveParameters
from schemas.steer import SteeringParameters

Primitive = Translate | Rotate | Curve

ANGLE_EPSILON_DEG = 1e-6
"""A goto's turn smaller than this is no turn."""


@dataclass(frozen=True)
class Leg:
    """One primitive move of a path: its figure and its commanded start and end in the path frame."""

    figure: Primitive
    start: Pose
    end: Pose


@dataclass(frozen=True)
class FigureEnd:
    """A figure of the path has ended: its odometric end pose (path frame) after `corrections`
    MoveMentor moves, and what is left against the commanded end pose (in its frame)."""

    index: int
    pose: Pose
    corrections: int
    residual: Pose
    within: bool
    """The residual is within MoveMentor's tolerance (heading and along-track)."""


def leg(figure: Primitive, start: Pose) -> Leg:
    return Leg(figure, start, compose(start, target_pose(figure)))


def legs_of(figure: Figure, start: Pose, field: str = "figure") -> list[Leg]:
    """The primitive legs of one figure of a path, from its commanded start pose (path frame).

    goto (the leJOS NXJ Navigator's goTo): turn to face the target, drive to it, turn to the
    commanded heading when one is given; turns are the short way round.
    """
    if not isinstance(figure, Goto):
        return [leg(figure, start)]
    check_goto(figure, field)
    legs: list[Leg] = []
    pose = start
    distance = math.hypot(figure.x_cm - start.x_cm, figure.y_cm - start.y_cm)
    if distance > 0.0:
        facing = math.degrees(math.atan2(figure.y_cm - start.y_cm, figure.x_cm - start.x_cm))
        turn = wrap_deg(facing - start.theta_deg)
        if abs(turn) > ANGLE_EPSILON_DEG:
            legs.append(leg(Rotate(turn, figure.power), pose))
            pose = legs[-1].end
        legs.append(leg(Translate(distance, figure.power), pose))
        pose = legs[-1].end
    if figure.theta_deg is not None:
        turn = wrap_deg(figure.theta_deg - pose.theta_deg)
        if abs(turn) > ANGLE_EPSILON_DEG:
            legs.append(leg(Rotate(turn, figure.power), pose))
    if not legs:
        raise InvalidInput(field, "goto: the path is at this pose already, there is nothing to drive")
    return legs


def commanded_legs(figures: Sequence[Figure], start: Pose = ORIGIN) -> list[list[Leg]]:
    """Every figure's legs along the commanded path (path frame), each from where the one before
    is commanded to end."""
    out: list[list[Leg]] = []
    pose = start
    for i, figure in enumerate(figures):
        out.append(legs_of(figure, pose, f"figures[{i}]"))
        pose = out[-1][-1].end
    return out


def path_target_poses(figures: Sequence[Figure], start: Pose = ORIGIN) -> list[Pose]:
    """The commanded end pose of every figure of a path, in the path frame."""
    return [legs[-1].end for legs in commanded_legs(figures, start)]


def path_legs(figures: Sequence[Figure], profile: DriveParameters, start: Pose = ORIGIN) -> list[list[Leg]]:
    """`commanded_legs`, each leg checked against the robot (refused with its figure's field): a
    path is planned whole before anything of it is queued."""
    legs = commanded_legs(figures, start)
    for i, figure_legs in enumerate(legs):
        for one in figure_legs:
            plan(one.figure, profile, f"figures[{i}]")
    return legs


def steer(one: Leg, pose: Pose, profile: DriveParameters, field: str = "figure") -> SteeringParameters:
    """Steering parameters of a leg for a robot at odometric `pose` (path frame).

    The drift controllers steer on ticks alone: their target ticks are planned for what is left
    of the leg along its own axis (the distance or the angle to the commanded end); the `lejon`
    controller gets the leg's ideal path and the robot's place in it as well.
    """
    offset = relative(one.start, pose)
    params = plan(_remaining(one.figure, offset), profile, field)
    return msgspec.structs.replace(params, reference=reference(one.figure, offset))


def standing_at(one: Leg, pose: Pose, profile: DriveParameters) -> bool:
    """The robot at odometric `pose` (path frame) is within half a tick of the leg's end along its
    axis (the distance or the angle left, either way): the nearest whole-tick target is where it
    stands, so the leg is done without motion. The ranges (`lejon_bus.ranges`) are for what a
    client asks; what is left of a leg in a path's frame is derived, and may be less than any
    figure a client could send (a ROTATE 5° after one that ended a tick over: 1° left)."""
    offset = relative(one.start, pose)
    figure, ranges = one.figure, Ranges.of(profile)
    if isinstance(figure, Translate):
        return abs(figure.distance_cm - offset.x_cm) < ranges.distance_cm[0]
    left = abs(figure.angle_deg - offset.theta_deg)
    if isinstance(figure, Rotate):
        return left < ranges.rotate_deg[0]
    outer = (figure.radius_cm + profile.axle_cm / 2.0) * math.radians(left) * Constants.of(profile).tpc
    return outer < MIN_TICKS


def _remaining(figure: Primitive, offset: Pose) -> Primitive:
    """The figure as the tick-based controllers can still drive it from `offset`."""
    if offset == ORIGIN:
        return figure
    if isinstance(figure, Translate):
        left = figure.distance_cm - offset.x_cm
        return figure if left * figure.distance_cm <= 0 else Translate(left, figure.power)
    left = figure.angle_deg - offset.theta_deg
    if left * figure.angle_deg <= 0:
        return figure
    return (
        Rotate(left, figure.power)
        if isinstance(figure, Rotate)
        else Curve(figure.radius_cm, left, figure.power)
    )


def tolerance(profile: DriveParameters, figure: Primitive, followed: bool = False) -> tuple[float, float]:
    """MoveMentor's (position cm, heading degrees): the profile's, or one tick of travel q_s and
    one heading quantum q_θ (a point rotation's for a ROTATE, eq. 1.2.10). A turn that a drive
    follows (a goto's first leg) is held to the finer quantum: its heading error would become a
    cross-track error over the drive."""
    coarse = (isinstance(figure, Rotate) and not followed) or profile.drive == "ddd"  # a DDD cannot pivot
    return _movementor(profile).coarse if coarse else _movementor(profile).fine


@dataclass(frozen=True)
class _MoveMentor:
    """What MoveMentor derives from a profile, once per profile (`per_profile`): every leg end of
    a batch of thousands of robots asks for it."""

    fine: tuple[float, float]
    """(position cm, heading degrees) after a leg that is not a lone ROTATE (q_θ of a curve)."""
    coarse: tuple[float, float]
    """After a ROTATE that no drive follows, or any leg of a DDD (q_θ of a point rotation)."""
    half: float
    """q_θ of a curve: half a ROTATE's heading step (one tick on one wheel)."""
    creep: int
    """The power level of the moves (CORRECTION_SPEED)."""


@per_profile
def _movementor(profile: DriveParameters) -> _MoveMentor:
    k = Constants.of(profile)
    m = profile.movementor
    position = m.tolerance_cm or k.q_s_cm
    return _MoveMentor(
        (position, m.tolerance_deg or k.q_theta_curve_deg),
        (position, m.tolerance_deg or k.q_theta_rotate_deg),
        k.q_theta_curve_deg,
        _creep(profile),
    )


def correction(one: Leg, pose: Pose, profile: DriveParameters, followed: bool = False) -> Primitive | None:
    """MoveMentor's next move for a robot at odometric `pose` after `one`, or None within tolerance.

    The error is split in the commanded end's frame: along-track, cross-track, heading. A heading
    beyond the tolerance is turned first: a ROTATE turns in steps of q_θ = 1/TPD (one tick on
    each wheel), so an odd number of half steps is turned on one wheel (a pivot, a CURVE of
    radius l/2, DD only); then an along-track error is driven off straight (after a ROTATE too:
    what the legs before it left along its heading). A cross-track error is left to the next
    leg, which is steered to its commanded pose and takes it out on the way: moving sideways
    takes three moves (turn, drive, turn back), which would cost more time than the figure.
    """
    return _correction(one, pose, profile, followed)[0]


def _correction(
    one: Leg, pose: Pose, profile: DriveParameters, followed: bool
) -> tuple[Primitive | None, Pose]:
    """`correction` and the error it was decided on (`pose` in the frame of the leg's end)."""
    position_tol, heading_tol = tolerance(profile, one.figure, followed)
    error = relative(one.end, pose)
    if abs(error.theta_deg) >= heading_tol:
        derived = _movementor(profile)
        half = derived.half
        steps = round(abs(error.theta_deg) / half)
        if steps % 2 == 1 and profile.drive == "dd":
            return Curve(
                profile.axle_cm / 2.0, -math.copysign(steps * half, error.theta_deg), derived.creep
            ), error
        return Rotate(-error.theta_deg, derived.creep), error
    if abs(error.x_cm) >= position_tol:
        return Translate(-error.x_cm, _movementor(profile).creep), error
    return None, error


CORRECTION_SPEED = 0.4
"""MoveMentor drives at the lowest level with this share of the top speed: slow enough to stop
on the tick, fast enough to move every drive (a DDD's lowest level does not turn it)."""


def _creep(profile: DriveParameters) -> int:
    """MoveMentor's power level (CORRECTION_SPEED)."""
    top = max(profile.velocity_vector)
    fast = [i for i, v in enumerate(profile.velocity_vector) if v >= CORRECTION_SPEED * top]
    return profile.power_min + fast[0]


class PathNavigator:
    """Where one path stands: the figure and leg being driven, MoveMentor's moves, the odometric
    pose in the path frame. The harness, the batch and the drive-model all drive paths with it."""

    def __init__(
        self,
        profile: DriveParameters,
        figures: Sequence[Figure],
        *,
        correct: bool | None = None,
        frame: Frame = "path",
        pose: Pose = ORIGIN,
        planned: Sequence[list[Leg]] | None = None,
    ) -> None:
        """`planned`: the path's legs as `path_legs` planned them from `pose`, when known (a batch
        plans a path once for all the robots that drive it; the legs are immutable)."""
        self.profile = profile
        self.figures = list(figures)
        self.correct = profile.movementor.enabled if correct is None else correct
        """MoveMentor after the figures whose own `correct` is None."""
        self.frame = frame
        self.pose = pose
        """Odometric pose in the path frame: every driven leg's local end pose composed."""
        self.index = 0
        self._planned = planned
        self._legs = legs_of(self.figures[0], pose, "figures[0]") if planned is None else planned[0]
        self._leg = 0
        self._moves = 0
        self._move: Leg | None = None

    @property
    def done(self) -> bool:
        return self.index >= len(self.figures)

    @property
    def current(self) -> Leg:
        """The leg to drive now: a planned one or MoveMentor's."""
        return self._move or self._legs[self._leg]

    @property
    def commanded(self) -> Pose:
        """The commanded end pose of the current figure (path frame)."""
        return self._legs[-1].end

    def params(self) -> SteeringParameters:
        return steer(self.current, self.pose, self.profile, f"figures[{self.index}]")

    @property
    def standing(self) -> bool:
        """The current leg needs no motion: less than half a tick of it is left (`standing_at`)."""
        return standing_at(self.current, self.pose, self.profile)

    def stand(self) -> FigureEnd | None:
        """End a `standing` leg where the robot is, without motion (as `finished`)."""
        return self.finished(ORIGIN)

    def finished(self, local: Pose) -> FigureEnd | None:
        """The current leg ended at `local` (relative to its real start): the figure's end, or
        None while it has more legs or MoveMentor's moves to drive (`current` then says which)."""
        self.pose = compose(self.pose, local)
        self._move = None
        planned = self._legs[self._leg]
        wanted = self.figures[self.index].correct
        correcting = self.correct if wanted is None else wanted
        followed = self._leg + 1 < len(self._legs)
        move, error = _correction(planned, self.pose, self.profile, followed)  # after every leg: a goto's too
        if correcting and move is not None and self._moves < self.profile.movementor.max_moves:
            self._moves += 1
            self._move = leg(move, self.pose)
            return None
        if self._leg + 1 < len(self._legs):
            self._leg += 1
            return None
        last = planned  # error is relative(last.end, pose), the residual
        end = FigureEnd(self.index, self.pose, self._moves, error, move is None)
        self.index += 1
        if not self.done:
            if self.frame == "figure":  # the 2006 report's rule: from where the robot stopped
                self._legs = legs_of(self.figures[self.index], self.pose)
            elif self._planned is not None:
                self._legs = self._planned[self.index]
            else:  # the commanded path goes on from the commanded end
                self._legs = legs_of(self.figures[self.index], last.end)
            self._leg, self._moves = 0, 0
        return end
