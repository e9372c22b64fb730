"""PyBullet, imported without its banner.

``import pybullet`` writes ``pybullet build time: ...`` to the process's stderr (file
descriptor 2, from C), so a command that imports it and then refuses a flag would print two
lines where the project promises one. The modules of this package import it from here, with
descriptor 2 pointed at the null device for the duration of the import (and left alone where
the process has no descriptor 2 to point). PyBullet's own errors are exceptions, unaffected.
"""

from __future__ import annotations

import os
import sys


def _import_quietly():
    sys.stderr.flush()
    try:
        saved = os.dup(2)
    except OSError:  # no stderr at all: nothing to keep clean
        import pybullet

        return pybullet
    try:
        null = os.open(os.devnull, os.O_WRONLY)
        try:
            os.dup2(null, 2)
            import pybullet
        finally:
            os.dup2(saved, 2)
            os.close(null)
    finally:
        os.close(saved)
    return pybullet


pb = _import_quietly()
