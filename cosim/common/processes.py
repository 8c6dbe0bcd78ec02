"""Processes on this host: whether one is alive (for locks and stale temporary folders).

Examples
--------
>>> import os
>>> pid_alive(os.getpid())
True
"""

from __future__ import annotations

import os


def pid_alive(pid: int) -> bool:
    """Whether a process with this pid exists on this host (one we may not signal counts).

    Parameters
    ----------
    pid : int
        The process id.

    Returns
    -------
    alive : bool
        True when ``kill(pid, 0)`` finds the process (or is refused permission).
    """
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True
