"""The closed test course of `lejon demo`, the evaluation's `course` figure and the browser test
(the 2006 report 4.3, fig. 4.2).

A rounded rectangle driven counter-clockwise: four straights, three quarter curves and, at the
last corner, a point rotation, so it holds every figure of the lejON API and ends where it started.
"""

from __future__ import annotations

from schemas.figures import Curve, Figure, Rotate, Translate

COURSE: tuple[Figure, ...] = (
    Translate(100.0),  # bottom straight, (0, 0) → (100, 0)
    Curve(30.0, 90.0),  # → (130, 30), heading 90°
    Translate(40.0),  # → (130, 70)
    Curve(30.0, 90.0),  # → (100, 100), heading 180°
    Translate(70.0),  # → (30, 100)
    Curve(30.0, 90.0),  # → (0, 70), heading 270°
    Translate(70.0),  # → (0, 0)
    Rotate(90.0),  # heading 360°: back at the start, facing as at the start
)
"""A closed 130 × 100 cm course of TRANSLATE, CURVE and ROTATE figures."""
