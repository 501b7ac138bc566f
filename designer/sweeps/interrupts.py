"""Interrupts of a running command: SIGINT and SIGTERM stop it, and nothing false is kept.

An interrupt that lands inside IPOPT is caught by CasADi: the solve ends with
``NonIpopt_Exception_Thrown`` and the ``KeyboardInterrupt`` is lost, so the design goes on and
a table would record the row as ``solver_failed``. While :func:`caught` is active (the command
line), the handler therefore only *records* an interrupt that arrives inside CasADi (nothing
reaches IPOPT, whose solve ends normally) and raises ``KeyboardInterrupt`` everywhere else;
:func:`check`, called after every design of a sweep or a table row and before any result is
kept, raises it for a recorded one. No result designed while an interrupt was pending is
ever returned, journalled or written.

A design is mostly CasADi (a 32-UAV fleet makes hundreds of solves), so a recorded interrupt
must not wait for the design's end (it did: 7.5-23.9 s on a 32-UAV fleet, issue 22): while
one is recorded, a watcher thread delivers the signal again every :data:`REDELIVER_S`, and
the first delivery that lands outside CasADi -- between two solves or rounds, in the
designer's own code -- raises. A single CasADi call can last seconds without returning to
Python (one IPOPT start of a 32-UAV fleet's joint allocation: ~1.2 s, no signal check), so a
command that keeps nothing before its final write (``designer design``, which calls
:func:`hard_exit_after`) ends the process itself when the interrupt is still pending after
that long: "interrupted; nothing was written", exit 130 -- unless its last outputs are
being written (:func:`final`), which then finish. Measured on the 32-UAV ring of
tests/test_cli_interrupts_prompt.py (2 cores, shared): 20 SIGINTs at random times, each
acted within 1.3 s.

Library callers, who do not enter :func:`caught`, keep Python's default handling.
"""

import contextlib
import os
import signal
import threading

#: Signal number of the pending interrupt (None: none).
_pending = None
_active = False
#: While an interrupt is recorded inside CasADi, it is delivered again this often (s).
REDELIVER_S = 0.05
_watcher = None
#: Seconds after which a still-pending interrupt ends the process (None: never).
_hard_exit_s = None
#: True while :func:`final` writes the last outputs (no hard exit then).
_finishing = False


def hard_exit_after(seconds):
    """In the block of :func:`caught`: end the process (exit 130, one line on stderr) when an
    interrupt is still pending ``seconds`` after it arrived. Only for a command whose outputs
    are all written at its end under :func:`final` (nothing to keep before)."""
    global _hard_exit_s
    if _active:
        _hard_exit_s = float(seconds)


class Interrupted(KeyboardInterrupt):
    """An interrupt by a signal (SIGINT or SIGTERM) of a command run under :func:`caught`."""

    def __init__(self, signum):
        super().__init__(signal.Signals(signum).name)
        self.signum = signum


def _in_casadi(frame):
    """The signal arrived while CasADi (C++) runs: the innermost Python frame is CasADi's."""
    while frame is not None:
        name = frame.f_code.co_filename.replace("\\", "/")
        if "/casadi/" in name:
            return True
        if "/designer/" in name or "/models/" in name:
            return False
        frame = frame.f_back
    return False


def _handler(signum, frame):
    global _pending
    _pending = signum
    if not _in_casadi(frame):
        _watcher_flag[0] = False
        raise Interrupted(signum)
    _watch()


def _watch():
    """Start the thread that delivers a recorded interrupt again until it is raised (module
    notes): one at a time, ending when the interrupt is raised or :func:`caught` ends."""
    global _watcher
    if _watcher is not None and _watcher.is_alive():
        return
    pid = os.getpid()

    def again():
        import sys
        import time

        since = time.monotonic()
        while _active and _pending is not None and _watcher_flag[0]:
            time.sleep(REDELIVER_S)
            if not (_active and _pending is not None and _watcher_flag[0]):
                return
            if (_hard_exit_s is not None and not _finishing
                    and time.monotonic() - since >= _hard_exit_s):
                sys.stderr.write("designer: interrupted; nothing was written\n")
                sys.stderr.flush()
                os._exit(130)
            try:
                os.kill(pid, _pending)
            except (OSError, TypeError):
                return

    _watcher_flag[0] = True
    _watcher = threading.Thread(target=again, name="designer-interrupt", daemon=True)
    _watcher.start()


#: [True] while the watcher may deliver (cleared once the interrupt is raised).
_watcher_flag = [False]


def pending():
    """The signal number of a recorded interrupt, or None."""
    return _pending


def check():
    """Raise :class:`Interrupted` when an interrupt is pending (a no-op otherwise)."""
    if _pending is not None:
        _watcher_flag[0] = False
        raise Interrupted(_pending)


@contextlib.contextmanager
def caught(*, keep_after=False):
    """SIGINT and SIGTERM raise :class:`Interrupted` (or are recorded inside CasADi) while
    the block runs; the previous handlers are restored afterwards.

    ``keep_after`` (the ``designer`` program): a block that ends normally has done its work
    and written its outputs, so a signal arriving after it, while the process exits, is
    ignored instead (the exit code stays the work's).
    """
    global _pending, _active, _hard_exit_s, _finishing
    if _active or threading.current_thread() is not threading.main_thread():
        yield
        return
    old = {s: signal.getsignal(s) for s in (signal.SIGINT, signal.SIGTERM)}
    _pending, _active, _hard_exit_s, _finishing = None, True, None, False
    done = False
    try:
        for s in old:
            signal.signal(s, _handler)
        yield
        done = True
    finally:
        for s, h in old.items():
            signal.signal(s, signal.SIG_IGN if done and keep_after else h)
        _active = False
        _pending = None
        _hard_exit_s = None
        _finishing = False


@contextlib.contextmanager
def final():
    """The block writes a command's last outputs. SIGINT and SIGTERM are held while it runs;
    once it has run the work is done, and a signal from then on (held or later) is ignored
    until :func:`caught` ends, so that the exit code is the work's. A block that raises is
    the work failing: the handlers are back, and a held signal is pending.

    Without :func:`caught` (a library call), a no-op.
    """
    global _pending, _finishing
    if not _active or threading.current_thread() is not threading.main_thread():
        yield
        return
    got = []

    def hold(signum, frame):
        got.append(signum)

    _finishing = True
    for s in (signal.SIGINT, signal.SIGTERM):
        signal.signal(s, hold)
    try:
        yield
    except BaseException:
        for s in (signal.SIGINT, signal.SIGTERM):
            signal.signal(s, _handler)
        _finishing = False
        if got:
            _pending = got[0]
        raise


@contextlib.contextmanager
def deferred():
    """Hold SIGINT and SIGTERM while the block runs (cleanup that must finish: stopping the
    workers, closing the journal); a signal that arrives meanwhile is delivered after it."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    got = []
    old = {s: signal.getsignal(s) for s in (signal.SIGINT, signal.SIGTERM)}
    try:
        for s in old:
            signal.signal(s, lambda signum, frame: got.append(signum))
        yield
    finally:
        for s, h in old.items():
            signal.signal(s, h)
        if got:
            signal.raise_signal(got[0])


def worker_setup(parent_pid):
    """In a worker process of a table: die with the parent, leave Ctrl-C to it.

    SIGINT (a terminal's Ctrl-C reaches the whole process group) is ignored: the parent
    stops and kills its workers, and no worker turns an interrupt into a failed row. The
    worker dies with its parent, SIGKILL included: Linux's parent-death signal where
    available, and a watchdog thread that polls the parent's pid everywhere.
    """
    import os
    import time

    signal.signal(signal.SIGINT, signal.SIG_IGN)
    try:
        import ctypes

        libc = ctypes.CDLL(None, use_errno=True)
        PR_SET_PDEATHSIG = 1
        libc.prctl(PR_SET_PDEATHSIG, int(signal.SIGKILL), 0, 0, 0)
    except (OSError, AttributeError):
        pass
    if os.getppid() != parent_pid:  # the parent died before the line above
        os._exit(1)

    def watch():
        while True:
            time.sleep(0.5)
            if os.getppid() != parent_pid:
                os._exit(1)

    threading.Thread(target=watch, name="designer-parent-watch", daemon=True).start()
