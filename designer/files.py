"""Writing files: JSON with fixed formatting, always atomically (temporary file, rename)."""

import json
import math
import os
import tempfile


def _clean(obj):
    """JSON-safe copy: numpy scalars to Python, non-finite floats to None."""
    if isinstance(obj, dict):
        return {str(k): _clean(v) for k, v in obj.items()}
    if isinstance(obj, list | tuple):
        return [_clean(v) for v in obj]
    if hasattr(obj, "item") and not isinstance(obj, str | bytes):
        obj = obj.item()
    if isinstance(obj, float) and not math.isfinite(obj):
        return None
    return obj


def dumps(data):
    """JSON text of plain data (numpy scalars become numbers, non-finite floats null; keys
    in the order given: the result's follows docs/results.md)."""
    return json.dumps(_clean(data), indent=2, allow_nan=False) + "\n"


def write_atomic(path, text, *, mode="w"):
    """Write ``text`` to ``path`` so that a reader sees the old file or the new one, whole."""
    path = os.fspath(path)
    if os.path.lexists(path) and not os.path.isfile(path):  # never rename over a device
        raise OutputError(f"{path!r} exists and is not a regular file; it is never replaced")
    folder = os.path.dirname(os.path.abspath(path))
    os.makedirs(folder, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=".tmp-", suffix=os.path.basename(path), dir=folder)
    umask = os.umask(0)
    os.umask(umask)
    os.chmod(tmp, 0o666 & ~umask)  # mkstemp makes 0600; the result is an ordinary file
    try:
        with os.fdopen(fd, mode) as fh:
            fh.write(text)
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise


# ---------------------------------------------------------------- outputs checked up front
class OutputError(ValueError):
    """An output path that cannot be written (bad usage: exit code 2, nothing written).

    The command line checks every output before any work is done, so that a long design or
    table never ends in a traceback over its output.
    """


def _first_existing(folder):
    """The nearest ancestor of ``folder`` (itself included) that exists."""
    while not os.path.lexists(folder):
        parent = os.path.dirname(folder)
        if parent == folder:
            break
        folder = parent
    return folder


def _check_folder(folder, option, path):
    """``folder`` exists as a writable folder, or could be created (its nearest existing
    ancestor is a writable folder)."""
    base = _first_existing(folder)
    if not os.path.isdir(base):
        raise OutputError(f"{option}: cannot write {path!r}: {base!r} is a file, not a folder")
    try:  # the real test (os.access says yes to root on a read-only file system)
        fd, probe = tempfile.mkstemp(prefix=".probe-", dir=base)
    except OSError as exc:
        raise OutputError(f"{option}: cannot write {path!r}: the folder {base!r} is not "
                          f"writable ({exc.strerror or exc})") from None
    os.close(fd)
    os.unlink(probe)


def _same_file(a, b):
    try:
        return os.path.samefile(a, b)
    except OSError:
        return os.path.realpath(a) == os.path.realpath(b)


def check_output_file(path, *, option="--out", suffixes=None, inputs=()):
    """Refuse an output file that cannot or must not be written (:class:`OutputError`).

    Refused: an empty path, a path ending in a separator, an unknown suffix (when
    ``suffixes`` is given: the known ones are listed), an existing folder or anything but a
    regular file (a device, a FIFO), one of the command's ``inputs``, and a place that cannot
    be written (under a file, or in a folder without write permission). Nothing is created.

    Returns
    -------
    str
        The path.
    """
    if path is None:
        return None
    path = os.fspath(path)
    if not path.strip():
        raise OutputError(f"{option}: the path is empty")
    if "\0" in path:
        raise OutputError(f"{option}: the path contains a NUL character")
    if path.endswith(("/", os.sep)):
        raise OutputError(f"{option}: {path!r} names a folder; give a file name")
    if suffixes is not None and not path.lower().endswith(tuple(suffixes)):
        known = list(suffixes)
        known = ", ".join(known[:-1]) + f" or {known[-1]}" if len(known) > 1 else known[0]
        raise OutputError(f"{option}: must end in {known} (the formats known), got {path!r}")
    if os.path.lexists(path):
        if os.path.isdir(path):
            raise OutputError(f"{option}: {path!r} is a folder; give a file name")
        if not os.path.isfile(path):
            raise OutputError(f"{option}: {path!r} exists and is not a regular file "
                              "(a device or a pipe); it is never replaced")
    for src in inputs:
        if src is not None and os.path.lexists(path) and _same_file(path, src):
            raise OutputError(f"{option}: {path!r} is the input file {os.fspath(src)!r}; "
                              "it would be overwritten")
    _check_folder(os.path.dirname(os.path.abspath(path)), option, path)
    return path


def check_output_folder(path, *, option="--out", inside=()):
    """Refuse an output folder that cannot be written (:class:`OutputError`): an empty path,
    an existing file or device, a place under a file or without write permission; ``inside``
    names entries the command writes in it (each must not be a folder where a file goes, or
    a file where a folder goes: a trailing "/" marks a folder). Nothing is created."""
    path = os.fspath(path)
    if not path.strip():
        raise OutputError(f"{option}: the path is empty")
    if "\0" in path:
        raise OutputError(f"{option}: the path contains a NUL character")
    if os.path.lexists(path) and not os.path.isdir(path):
        raise OutputError(f"{option}: {path!r} exists and is not a folder")
    _check_folder(os.path.abspath(path), option, path)
    for name in inside:
        entry = os.path.join(path, name.rstrip("/"))
        want_dir = name.endswith("/")
        if not os.path.lexists(entry):
            continue
        if want_dir and not os.path.isdir(entry):
            raise OutputError(f"{option}: {entry!r} exists and is not a folder")
        if not want_dir and not os.path.isfile(entry):
            raise OutputError(f"{option}: {entry!r} exists and is not a regular file")
    return path
