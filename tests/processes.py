"""The child processes of the test process: that a build, a pool or a cluster leaves none."""

import os
import time


def children():
    """Live (not zombie) child processes of this one, multiprocessing's resource tracker
    aside (one per process, kept until it exits)."""
    out = set()
    me = os.getpid()
    for entry in os.listdir("/proc"):
        if not entry.isdigit():
            continue
        try:
            with open(f"/proc/{entry}/stat", "rb") as fh:
                fields = fh.read().rsplit(b")", 1)[1].split()
            with open(f"/proc/{entry}/cmdline", "rb") as fh:
                cmdline = fh.read()
        except OSError:
            continue
        if int(fields[1]) == me and fields[0] != b"Z" and b"resource_tracker" not in cmdline:
            out.add(int(entry))
    return out


def left_after(before, wait_s=10.0):
    """The children started since ``before`` still alive after up to ``wait_s`` s."""
    deadline = time.monotonic() + wait_s
    while True:
        new = children() - before
        if not new or time.monotonic() > deadline:
            return new
        time.sleep(0.05)


def tagged(marker):
    """Pids of live (not zombie) processes whose environment holds ``marker``
    ("NAME=value": a run's tag, inherited by its workers)."""
    pids = []
    needle = marker.encode()
    for entry in os.listdir("/proc"):
        if not entry.isdigit():
            continue
        try:
            with open(f"/proc/{entry}/environ", "rb") as fh:
                if needle not in fh.read().split(b"\0"):
                    continue
            with open(f"/proc/{entry}/stat", "rb") as fh:
                state = fh.read().rsplit(b")", 1)[1].split()[0]
        except OSError:
            continue
        if state != b"Z":
            pids.append(int(entry))
    return pids
