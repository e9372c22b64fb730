"""The checks of a :class:`~neurovm.sim.world.World`'s arguments (its number of bases, its
switches and solver settings), kept apart from the World itself."""

from __future__ import annotations

import math
import numbers

import numpy as np

from neurovm import limits
from neurovm.errors import NeurovmError

#: Most settle_steps a World takes (100 s of simulated time).
MAX_SETTLE_STEPS = 24_000
#: Most solver_iterations a World takes: 200 times Bullet's default. (kin32 X2: 2**31 was
#: PyBullet's OverflowError at the first reset, and 10**9 with solver_residual 0 never
#: finished the reset's settling; 10**5 took 13 s for its 72 steps.)
MAX_SOLVER_ITERATIONS = 10_000


def checked_bases(num_bases) -> int:
    """``num_bases`` of a PyBullet world or pose table: an integer from 2 to
    ``limits.MAX_BASES`` (as every problem's), else a one-line NeurovmError."""
    # (sim30 A12: numpy's integers were refused as "must be an integer")
    if (isinstance(num_bases, bool) or not isinstance(num_bases, numbers.Integral)
            or not 2 <= num_bases <= limits.MAX_BASES):
        raise NeurovmError(f"num_bases must be an integer from 2 to {limits.MAX_BASES}, "
                           f"got {repr(num_bases)[:40]}")
    return int(num_bases)



def check_settings(**kw) -> None:
    """A World's switches are booleans, its solver settings numbers in range (fuzz24 C5:
    fast="no" was taken as true, solver_iterations -1 and residual NaN went to PyBullet)."""
    from neurovm.trace import checked_bool, checked_count

    for name, value in kw.items():
        if name == "solver_iterations":
            if checked_count(value, name, 1) > MAX_SOLVER_ITERATIONS:
                raise ValueError(f"solver_iterations must be at most {MAX_SOLVER_ITERATIONS}, "
                                 f"got {value}")
        elif name == "settle_steps":
            if checked_count(value, name) > MAX_SETTLE_STEPS:
                raise ValueError(f"settle_steps must be at most {MAX_SETTLE_STEPS}, got {value}")
        elif name == "solver_residual":  # (numpy numbers too: fuzz25 C1)
            if (isinstance(value, (bool, np.bool_)) or not isinstance(value, numbers.Real)
                    or not math.isfinite(value) or value < 0):
                raise ValueError(f"solver_residual must be a finite number >= 0, got "
                                 f"{value!r:.40}")
        else:
            checked_bool(value, name)
