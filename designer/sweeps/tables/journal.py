"""The journal of an interrupted table build, and the progress line of a long one.

Each finished chunk of rows is appended to ``OUT.partial.jsonl`` in one write (a header line
with the grid's digest first); ``--resume`` keeps the rows found there. A line torn by the
interruption ends the reading: the rows from there are redone.
"""

import json
import os
import sys
import time

from designer.inputs.checks import ScenarioError


def journal_path(out):
    """Where the journal of a table written to ``out`` lives."""
    return f"{out}.partial.jsonl"


def read_journal(path, digest):
    """Rows already computed by an interrupted run (a torn last line is dropped)."""
    rows = {}
    if not os.path.exists(path):
        return rows
    with open(path, encoding="utf-8") as fh:
        lines = fh.read().split("\n")
    if not lines or not lines[0]:
        return rows
    try:
        head = json.loads(lines[0])
    except json.JSONDecodeError:
        return rows
    if head.get("grid_digest") != digest:
        raise ScenarioError(f"--resume: {path} belongs to another grid "
                            f"(digest {head.get('grid_digest')}, this grid {digest})")
    for line in lines[1:]:
        if not line:
            continue
        try:
            r = json.loads(line)
        except json.JSONDecodeError:
            break  # torn by the interruption: redo from here
        rows[r["index"]] = r
    return rows


class Progress:
    """Rows done, rate and time left on stderr (tqdm when installed)."""

    def __init__(self, total, done, enabled):
        self.total, self.done, self.enabled = total, done, enabled
        self.t0 = time.perf_counter()
        self.start_done = done
        self.bar = None
        if enabled:
            try:
                from tqdm import tqdm
            except ImportError:
                tqdm = None
            if tqdm is not None:
                self.bar = tqdm(total=total, initial=done, unit="row", file=sys.stderr)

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
        print(f"\rrows {self.done}/{self.total}  {rate:.1f} rows/s  {left:.0f} s left   ",
              end="", file=sys.stderr, flush=True)

    def close(self):
        if self.bar is not None:
            self.bar.close()
        elif self.enabled:
            print(file=sys.stderr)


