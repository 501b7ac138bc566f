"""How every command that ends in one result file hands it over (design, lookup, validate)."""

import sys


def emit(args, text, lines):
    """Write the result ``text`` atomically to ``args.out`` (when given), then print it with
    ``--json`` or else the summary ``lines`` and where the file went. Once the file is
    written the work is done: an interrupt no longer changes the exit code."""
    from designer.files import write_atomic
    from designer.sweeps import interrupts

    with interrupts.final():
        if args.out is not None:
            write_atomic(args.out, text)
        if args.json:
            sys.stdout.write(text)
        else:
            for line in lines:
                print(line)
            if args.out is not None:
                print(f"result written to {args.out}")
