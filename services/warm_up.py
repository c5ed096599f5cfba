"""Compile (or load from numba's cache) every kernel a robot's services run, before they start.

numba compiles a kernel at its first call for each new argument signature: several seconds on a
cold cache (a fresh install, a numba, numpy or Python upgrade, an emptied `NUMBA_CACHE_DIR`),
about 0.3 s to load it from the cache. Inside a running realtime loop that first call is a steerer
that has not answered for seconds, and the drive-model rightly fails the figure for a stalled
steerer. So the daemon calls `warm_up` for a robot before any of its services declares itself
alive and before the simulated RCX's clock starts: one short figure in process through the cores
the services themselves run (`harness.lockstep.simulate`: `RcxSimCore`, `SteererCore`, the same loop),
with the robot's own profile, so each kernel is compiled for exactly the argument types the
services pass. Under the `lejon` controller: the one with a kernel, which any figure may ask for
whatever the profile's default. The threaded compilations (`kernel_threads.threaded`) are left out: they
run from `kernel_threads.PARALLEL_ROBOTS` robots in one batch, which a service never steps.
"""

from __future__ import annotations

from schemas.figures import Translate
from schemas.profile import DriveParameters
from services.harness.lockstep import simulate

WARM_UP_CM = 2.0
"""The warm-up figure: a few time bases of every kernel (the sample step, the internal steps, a
stop on the tick), over in milliseconds once compiled."""


def warm_up(profile: DriveParameters) -> None:
    """Compile every kernel the simulated RCX and the steerer call for `profile` (blocking: call
    it in a thread from a running loop). Pure: it changes nothing but numba's dispatchers."""
    simulate(profile, [Translate(WARM_UP_CM, correct=False)], controller="lejon", seed=0, noise=True)
