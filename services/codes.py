"""The integer codes and array types of the steerer's and the simulated RCX's array code, in one
place because both speak them and neither imports the other.

Motor outputs travel as integer arrays: `mode` indexes `MODES` (the wire's MotorMode, in its
order), `power` is the level. Our controller's legs carry their kind as TRANSLATE, ROTATE, CURVE,
which its compiled kernel reads too.
"""

from __future__ import annotations

from typing import get_args

import numpy as np
import numpy.typing as npt

from schemas.rcx import MotorMode

IntArray = npt.NDArray[np.int64]
BoolArray = npt.NDArray[np.bool_]

MODES: tuple[MotorMode, ...] = get_args(MotorMode)
FORWARD, BACKWARD, STOP, FLOAT = (MODES.index(m) for m in ("forward", "backward", "stop", "float"))

TRANSLATE, ROTATE, CURVE = 0, 1, 2
"""A leg's kind in our controller's arrays (`LegArrays.kind`)."""
