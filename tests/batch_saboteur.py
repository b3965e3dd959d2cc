"""Test helper, run inside batch workers: a path marked so kills its worker process mid-path.

The first joint of the first waypoint carries the mark.  ``ONCE`` kills the
first worker that runs it (a flag file records that it happened), ``ALWAYS``
every one.  The kill is a real SIGKILL of the worker process, from inside the
retime call.
"""

import os
import signal

from distributed import WorkerPlugin

ONCE = 0.123456789
ALWAYS = 0.987654321


def install(flag_dir: str) -> None:
    """Wrap ``jointtime.batch.retime`` in this process (an initializer / worker plugin)."""
    from jointtime import batch

    real = getattr(batch, "_unsabotaged_retime", batch.retime)
    batch._unsabotaged_retime = real

    def retime(path, limits, *args, **kwargs):
        mark = float(path.waypoints[0, 0])
        if mark == ALWAYS or (mark == ONCE and _first_time(flag_dir)):
            os.kill(os.getpid(), signal.SIGKILL)
        return real(path, limits, *args, **kwargs)

    batch.retime = retime


def uninstall() -> None:
    from jointtime import batch

    batch.retime = getattr(batch, "_unsabotaged_retime", batch.retime)


def _first_time(flag_dir: str) -> bool:
    try:
        os.close(os.open(os.path.join(flag_dir, "once"), os.O_CREAT | os.O_EXCL))
    except FileExistsError:
        return False
    return True


class DaskPlugin(WorkerPlugin):
    """Installs the saboteur on every worker, including the ones a nanny restarts after a kill."""

    def __init__(self, flag_dir: str):
        self.flag_dir = flag_dir

    def setup(self, worker) -> None:
        install(self.flag_dir)

    def teardown(self, worker) -> None:
        uninstall()
