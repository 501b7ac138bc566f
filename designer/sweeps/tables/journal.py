"""The journal of an interrupted table build, and the progress line of a long one.

Each finished chunk of rows is appended to ``OUT.partial.jsonl`` in one write (a header line
with the grid's digest first), each row on a line ``CHECKSUM JSON``; ``--resume`` keeps the
rows whose checksum holds. A line torn by an interruption or edited by hand is redone.
"""

import hashlib
import json
import os
import sys
import time

from designer.files import write_atomic
from designer.inputs.checks import ScenarioError


def journal_path(out):
    """Where the journal of a table written to ``out`` lives."""
    return f"{out}.partial.jsonl"


def _checksum(digest, text):
    """16 hex digits of SHA-256 over the grid's digest and a row's JSON text."""
    return hashlib.sha256(f"{digest}\n{text}".encode()).hexdigest()[:16]


def journal_line(digest, row):
    """One journal line: ``CHECKSUM JSON`` (the checksum ties the row to its grid)."""
    text = json.dumps(row)
    return f"{_checksum(digest, text)} {text}\n"


def journal_head(digest, schema):
    """The journal's first line: the grid's digest and the table schema."""
    return json.dumps({"grid_digest": digest, "schema": schema}) + "\n"


def _row_of_line(line, digest, columns):
    """The row of a journal line, or None when the line is torn, edited or not a row."""
    check, _, text = line.partition(" ")
    if len(check) != 16 or _checksum(digest, text) != check:
        return None
    try:
        row = json.loads(text)
    except (json.JSONDecodeError, RecursionError):
        return None
    if not isinstance(row, dict) or (columns is not None and list(row) != list(columns)):
        return None
    if isinstance(row.get("index"), bool) or not isinstance(row.get("index"), int):
        return None
    return row


def _lines(path):
    """(the lines of a journal, its first line decoded; None when unusable), or (None, None)
    when there is none."""
    if not os.path.exists(path):
        return None, None
    try:
        with open(path, "rb") as fh:
            lines = fh.read().split(b"\n")
    except OSError as exc:
        raise ScenarioError(f"--resume: cannot read {path} ({exc.strerror or exc})") from None
    try:
        return lines, json.loads(lines[0].decode("utf-8"))
    except (UnicodeDecodeError, json.JSONDecodeError, RecursionError):
        return lines, None


def read_journal(path, digest, *, columns=None, n_rows=None):
    """Rows already computed by an interrupted run.

    Every line carries a checksum of its row (and the grid's digest): a line that is torn
    by an interruption, edited by hand, undecodable or from another grid is not a row, and
    its row is redone (never trusted, never an error). A journal whose first line names
    another grid is refused (:class:`ScenarioError`: it would be overwritten).

    Returns
    -------
    dict
        index -> row, for the lines that check.
    """
    rows = {}
    lines, head = _lines(path)
    if not isinstance(head, dict):  # none, or no usable head: everything is redone
        return rows
    if head.get("grid_digest") != digest:
        raise ScenarioError(f"--resume: {path} belongs to another grid "
                            f"(digest {head.get('grid_digest')}, this grid {digest})")
    for raw in lines[1:]:
        try:
            line = raw.decode("utf-8")
        except UnicodeDecodeError:
            continue
        row = _row_of_line(line, digest, columns)
        if row is None:
            continue
        i = row["index"]
        if (n_rows is not None and not 0 <= i < n_rows) or i in rows:
            continue
        rows[i] = row
    return rows


#: The schema named by a probe journal's first line.
PROBES_SCHEMA = "designer.probes/1"
#: The keys of a cell's certification record (designer.sweeps.tables.certify.certify_cell).
_RECORD_KEYS = ("index", "cell", "certified", "probes", "extra_probes", "worst_tangency_error",
                "tangency_error_range", "worst_overload_ratio", "reason", "axis_change")


def probe_journal_path(journal):
    """Where the probe records of a certified build are journalled, beside the first rows'
    journal ``OUT.partial.jsonl``: ``OUT.partial.probes.jsonl``."""
    stem = journal[:-len(".jsonl")] if journal.endswith(".jsonl") else journal
    return f"{stem}.probes.jsonl"


def probes_key(digest, settings):
    """What a probe journal belongs to: the grid file's digest and every certify setting
    (a record is valid only for the rows and probes they make)."""
    return f"{digest} " + json.dumps(dict(sorted(settings.items())), sort_keys=True)


class ProbeJournal:
    """The cells' certification records of a build, journalled as each group of cells is
    probed (``CHECKSUM JSON`` lines after a head naming :func:`probes_key`), so that a
    resumed build flies only the probes of the cells it lacks.

    With ``resume``, the records whose checksum holds are read (:attr:`records`, by the
    cells' bounds) and kept; a journal of other settings or another grid is not trusted
    (:attr:`discarded`) and is started again, like a missing one. ``key`` names a record's
    cell (:func:`designer.sweeps.tables.certify.bounds_key` of its ``cell``)."""

    def __init__(self, path, digest, settings, *, key, resume=False):
        self.path = path
        self.key = probes_key(digest, settings)
        self.records = {}
        self.discarded = False
        if resume:
            self.records, self.discarded = _read_probes(path, self.key, key)
        head = json.dumps({"grid_digest": digest, "certify": dict(sorted(settings.items())),
                           "schema": PROBES_SCHEMA}) + "\n"
        write_atomic(path, head + "".join(journal_line(self.key, r)
                                          for r in self.records.values()))
        self.file = open(path, "a", encoding="utf-8")  # noqa: SIM115 - see close()

    def add(self, records):
        """Journal a group of cells' records in one write."""
        self.file.write("".join(journal_line(self.key, r) for r in records))
        self.file.flush()

    def close(self):
        self.file.close()


def _read_probes(path, key, cell_key):
    """(records by ``cell_key`` of their cells' bounds, whether a journal there was of
    another key)."""
    out = {}
    lines, head = _lines(path)
    if lines is None:
        return out, False
    if not isinstance(head, dict) or head.get("schema") != PROBES_SCHEMA or probes_key(
            head.get("grid_digest"), head.get("certify") or {}) != key:
        return out, True
    for raw in lines[1:]:
        try:
            check, _, text = raw.decode("utf-8").partition(" ")
        except UnicodeDecodeError:
            continue
        if len(check) != 16 or _checksum(key, text) != check:
            continue
        try:
            rec = json.loads(text)
            if not isinstance(rec, dict) or tuple(rec) != _RECORD_KEYS:
                continue
            out.setdefault(cell_key(rec["cell"]), rec)
        except (json.JSONDecodeError, RecursionError, TypeError, ValueError, AttributeError):
            continue
    return out, False


class TableLock:
    """An exclusive lock on a table's output (``OUT.lock``), so that two builds never write
    one table at once; the second is refused at once with a clear message.

    The lock is the kernel's (``flock``): it goes with the process, so a killed build leaves
    at most the empty file ``OUT.lock``, which the next build takes over.
    """

    def __init__(self, out):
        self.path = f"{out}.lock"
        self.fd = None

    def acquire(self):
        try:
            import fcntl
        except ImportError:  # no flock (Windows): no lock
            return self
        while True:
            fd = os.open(self.path, os.O_RDWR | os.O_CREAT, 0o666)
            try:
                fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
            except OSError:
                try:
                    holder = os.read(fd, 32).decode("ascii", "replace").strip()
                finally:
                    os.close(fd)
                who = f" (process {holder})" if holder.isdigit() else ""
                raise ScenarioError(
                    f"--out: another `designer table` is writing {self.path[:-5]}{who}; "
                    "wait for it to finish, or choose another --out") from None
            try:
                same = os.stat(self.path).st_ino == os.fstat(fd).st_ino
            except FileNotFoundError:
                same = False
            if same:  # not a lock file its last holder removed meanwhile
                os.ftruncate(fd, 0)
                os.write(fd, str(os.getpid()).encode())
                self.fd = fd
                return self
            os.close(fd)

    def release(self):
        if self.fd is None:
            return
        try:
            os.unlink(self.path)
        except FileNotFoundError:
            pass
        os.close(self.fd)
        self.fd = None

    def __enter__(self):
        return self.acquire()

    def __exit__(self, *exc):
        self.release()


class Progress:
    """Rows (or ``unit``) done, rate and time left on stderr (tqdm when installed)."""

    def __init__(self, total, done, enabled, *, unit="row", desc=None):
        self.total, self.done, self.enabled = total, done, enabled
        self.unit, self.desc = unit, desc
        self.t0 = time.perf_counter()
        self.start_done = done
        self.bar = None
        if enabled:
            try:
                from tqdm import tqdm
            except ImportError:
                tqdm = None
            if tqdm is not None:
                self.bar = tqdm(total=total, initial=done, unit=unit, desc=desc, file=sys.stderr)

    def grow(self, n):
        """``n`` more to do than said at the start (a cell's extra probes)."""
        self.total += n
        if self.bar is not None:
            self.bar.total = self.total
            self.bar.refresh()

    def update(self, n):
        self.done += n
        if not self.enabled:
            return
        if self.bar is not None:
            self.bar.update(n)
            return
        dt = time.perf_counter() - self.t0
        rate = (self.done - self.start_done) / dt if dt > 0 else 0.0
        left = (self.total - self.done) / rate if rate > 0 else float("nan")
        what = f"{self.desc}: {self.unit}s" if self.desc else f"{self.unit}s"
        print(f"\r{what} {self.done}/{self.total}  {rate:.1f} {self.unit}s/s  "
              f"{left:.0f} s left   ",
              end="", file=sys.stderr, flush=True)

    def close(self):
        if self.bar is not None:
            self.bar.close()
        elif self.enabled:
            print(file=sys.stderr)


