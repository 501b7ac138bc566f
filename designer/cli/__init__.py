"""The ``designer`` command line (also ``python -m designer``): one module per command.

Exit codes (docs/cli.md): 0 designed and validated, or no conflict; 1 infeasible or failed
validation (the result file is still written); 2 bad input or usage, an output that cannot
be written included (one line on stderr, no output file; outputs are checked before any
work); 130 interrupted by SIGINT or SIGTERM (one line saying what was kept).

Each command module has ``register(subparsers)`` (which sets ``func``, taking the parsed
arguments and returning the exit code) and imports what it runs only when it runs, so that
``designer design`` does not pay for matplotlib or the sweeps.
"""

import argparse
import os
import sys

from designer.cli import (
    design,
    dispersion,
    export,
    feasibility,
    lookup,
    plot,
    report,
    table,
    validate,
)
from designer.files import OutputError
from designer.inputs.checks import ScenarioError
from designer.version import __version__

#: The commands, in the order ``designer --help`` lists them.
COMMANDS = (design, feasibility, table, lookup, validate, export, plot, report, dispersion)


#: A pending interrupt of ``designer design`` ends the process after this long at most
#: (docs/cli.md: Ctrl-C acts within about a second; designer.sweeps.interrupts).
HARD_EXIT_S = 1.0


class UsageError(ScenarioError):
    """Bad command-line usage (exit code 2)."""


class _Parser(argparse.ArgumentParser):
    def error(self, message):  # one line, exit code 2, no usage dump
        raise UsageError(f"usage: {message}")


def build_parser():
    """The ``designer`` parser with every command."""
    parser = _Parser(prog="designer",
                     description="Offset-guidance gain designer (CasADi/IPOPT). "
                                 "Formats: docs/ in the repository.")
    parser.add_argument("--version", action="version", version=f"designer {__version__}")
    sub = parser.add_subparsers(dest="command", parser_class=_Parser, metavar="COMMAND")
    for module in COMMANDS:
        module.register(sub)
    return parser


def main(argv=None):
    """Run the command line; returns the exit code."""
    from designer.sweeps import interrupts

    program = argv is None  # run as the program, not called by a test or a script
    if program and not isinstance(sys.stdout, _PipeSafe):
        sys.stdout = _PipeSafe(sys.stdout)
    try:
        with interrupts.caught(keep_after=program):
            argv = sys.argv[1:] if argv is None else list(argv)
            parser = build_parser()
            args = parser.parse_args(argv)
            if getattr(args, "func", None) is None:
                names = ", ".join(m.NAME for m in COMMANDS)
                raise UsageError(f"usage: designer COMMAND ... with COMMAND one of {names} "
                                 "(see designer --help)")
            if args.command == "design":  # nothing is kept before its final write
                interrupts.hard_exit_after(HARD_EXIT_S)
            return args.func(args)
    except (ScenarioError, OutputError) as exc:
        print(f"designer: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt as exc:
        # what was kept: the table's journal, or nothing (outputs are written atomically)
        kept = getattr(exc, "kept", None) or "nothing was written"
        print(f"designer: interrupted; {kept}", file=sys.stderr)
        return 130


class _PipeSafe:
    """Standard output whose reader may go away (``designer design ... | head -1``).

    What the reader did not read is no error of the command, whose files are written before
    its summary: on a broken pipe the rest of the output goes to the null device (so that
    neither this write nor the interpreter's flush at exit raises) and the command ends with
    its own exit code (Python's documented recipe, "Note on SIGPIPE" in the signal module).
    """

    def __init__(self, stream):
        self._stream = stream

    def _broken(self):
        try:
            devnull = os.open(os.devnull, os.O_WRONLY)
            os.dup2(devnull, self._stream.fileno())
            os.close(devnull)
        except (OSError, ValueError):
            pass

    def write(self, text):
        try:
            return self._stream.write(text)
        except BrokenPipeError:
            self._broken()
            return len(text)

    def flush(self):
        try:
            self._stream.flush()
        except BrokenPipeError:
            self._broken()

    def __getattr__(self, name):
        return getattr(self._stream, name)


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
