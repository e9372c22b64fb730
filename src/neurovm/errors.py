"""The one exception type for errors a user can cause.

The CLI prints ``str(error)`` on one line and exits with status 2. Messages name the file,
line and what to change where that is known (``FILE:LINE:COL: message``).
"""

from __future__ import annotations


class NeurovmError(Exception):
    """A user-caused error: bad program, bad problem file, codec too small, bad flag value."""

