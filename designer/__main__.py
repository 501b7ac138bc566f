"""``python -m designer`` and the ``designer`` command: the command line of :mod:`designer.cli`.

Until the command line takes over SIGINT and SIGTERM (:mod:`designer.sweeps.interrupts`, once
its imports are done: 0.2 s or more on a busy machine), a signal ends the process at once with
exit code 130 and the one line every interrupt gets: nothing has been read or written yet.
Only the command installs this; ``import designer`` leaves Python's own handling alone.
"""

import os
import signal
import sys


def _starting(signum, frame):
    os.write(2, b"designer: interrupted; nothing was done (the command was starting)\n")
    os._exit(130)


def entry():
    """The ``designer`` command (the console script)."""
    defaults = {sig: signal.signal(sig, _starting) for sig in (signal.SIGINT, signal.SIGTERM)}
    from designer.cli import main

    for sig, handler in defaults.items():  # main takes them over at once, and gives back
        signal.signal(sig, handler)  # Python's own (not this start-up one) when it is done
    return main()


if __name__ == "__main__":
    sys.exit(entry())
