"""The first line of every design summary (pair, 3D pair, fleet): the outcome, and with
targets the mission's verdict first (CONTRACT.md section 5)."""


def headline(result):
    """The summary's first line: the scenario and its outcome; with targets, a mission that
    failed says so first, and which part failed (CONTRACT.md section 5)."""
    m = getattr(result, "mission", None)
    if result.success and m is not None and not m.success:
        return (f"scenario {result.name}: MISSION FAILED: {m.message}; the avoidance "
                f"(phase 1) is {result.message}")
    return f"scenario {result.name}: {result.message}"
