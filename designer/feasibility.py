"""Which splits of the velocity change are flyable, and the allocation rules (issue 3).

``feasibility`` sweeps A's share of the relative-velocity change (paper, section 3, eqs. (7),
(11)) over a grid, runs the real design (IPOPT + forward validation) at every share, and finds
the ends of each feasible interval by bisection on the design's own success, to ``tol``
(1e-3 by default). Each end is explained by the design just outside it (the failing UAV's
message, e.g. "UAV A needs 3.00 g for share 0.542; its limit is 3 g").

``choose_share`` implements the ``[allocation] rule`` values other than ``"share"``:

- ``"importance"``: the more important UAV manoeuvres less, share_A = w_B / (w_A + w_B);
- ``"optimal"``: the share that minimises the comprehensive index over the feasible
  interval(s), by default ``sum_i peak_i / limit_i``; in general
  ``sum_i (w_peak * peak_i/limit_i + w_energy * energy_i + w_time * t_reach_i)``
  (energy = int n^2 dt in g^2 s, t_reach in s), the weights from ``[allocation.index_weights]``.

Notes
-----
Feasibility is found on a grid, then refined at every change of the outcome between two grid
neighbours. An infeasible island narrower than the grid step, or a feasible one, is not seen;
the default step 0.01 is far below the width of any island met on the paper's encounters.
"""

from dataclasses import replace
import csv
import io
import math
import sys

#: Grid step of the sweep that the allocation rules use to find the feasible interval(s).
RULE_GRID_STEP = 0.05
#: Bisection tolerance on the interval ends (issue 3: 1e-3).
TOL = 1e-3
#: Index of a share that does not design (the minimiser must never settle there).
PENALTY = 1e6

ROW_FIELDS = ("share", "success", "status", "peak_A_g", "limit_A_g", "peak_B_g", "limit_B_g",
              "needed_A_g", "needed_B_g", "t_reach_A_s", "t_reach_B_s", "tangency_error",
              "binding")


# ---------------------------------------------------------------- one share
def _design(scenario, share, program, warm=None):
    from designer.pipeline import design

    return design(scenario, share=float(share), program=program, phase2=False, warm=warm)


def _binding(data):
    """(uav name, message) of what stopped a failed design."""
    for u in data.get("uavs") or []:
        if u.get("message") and u.get("gains") is None:
            return u["name"], u["message"]
    return None, data.get("message", "")


def row_of(share, result):
    """One row of the sweep table from a design result."""
    data = result.data
    uavs = data.get("uavs") or [{}, {}]
    val = data.get("validation") or {}
    ua, ub = uavs[0], uavs[1]
    return {
        "share": float(share),
        "success": bool(result.success),
        "status": result.status,
        "peak_A_g": ua.get("peak_overload_g"),
        "limit_A_g": ua.get("max_overload_g"),
        "peak_B_g": ub.get("peak_overload_g"),
        "limit_B_g": ub.get("max_overload_g"),
        # the least peak a UAV would need for its share, where its limit binds
        "needed_A_g": ua.get("needed_overload_g"),
        "needed_B_g": ub.get("needed_overload_g"),
        "t_reach_A_s": ua.get("t_reach_s"),
        "t_reach_B_s": ub.get("t_reach_s"),
        "tangency_error": val.get("tangency_error"),
        "binding": "" if result.success else _binding(data)[1] or result.message,
    }


# ---------------------------------------------------------------- the sweep
def share_grid(start=0.0, stop=1.0, step=0.01):
    """Shares ``start, start+step, ..., stop`` (stop included when on the grid), in [0, 1].

    Raises
    ------
    ValueError
        When the range is outside [0, 1], empty, or the step is not > 0.
    """
    for name, v in (("start", start), ("stop", stop), ("step", step)):
        if not math.isfinite(v):
            raise ValueError(f"`{name}` must be finite, got {v!r}")
    if not 0.0 <= start <= 1.0 or not 0.0 <= stop <= 1.0:
        raise ValueError(f"shares must lie in [0, 1], got {start:g}:{stop:g}")
    if stop < start:
        raise ValueError(f"`stop` must be >= `start`, got {start:g}:{stop:g}")
    if step <= 0.0:
        raise ValueError(f"`step` must be > 0, got {step!r}")
    n = int(math.floor((stop - start) / step + 1e-9))
    grid = [round(start + i * step, 12) for i in range(n + 1)]
    if stop - grid[-1] > 1e-9:
        grid.append(float(stop))
    return grid


def _bisect(scenario, good, bad, program, tol):
    """Shrink [good, bad] (good designs, bad does not) to width <= tol.

    Returns (good, bad, result at bad, evaluations).
    """
    bad_result = None
    n = 0
    while abs(bad - good) > tol:
        mid = 0.5 * (good + bad)
        r = _design(scenario, mid, program)
        n += 1
        if r.success:
            good = mid
        else:
            bad, bad_result = mid, r
    if bad_result is None:
        bad_result = _design(scenario, bad, program)
        n += 1
    return good, bad, bad_result, n


def _end_reason(result, side, share):
    """'below 0.12 B exceeds 3 g (UAV B needs 3.01 g for share 0.119; its limit is 3 g)'."""
    name, msg = _binding(result.data)
    if result.status == "infeasible" and name is not None and "needs" in msg:
        limit = next(u["max_overload_g"] for u in result.data["uavs"] if u["name"] == name)
        return f"{side} {share:.4g} {name}'s {limit:g} g limit binds ({msg})"
    return f"{side} {share:.4g} the design fails: {msg or result.message}"


def _range_end(row, which):
    """Why an interval ends at the end of the swept range."""
    s = row["share"]
    if which == "low" and s == 0.0:
        return (f"share cannot go below 0: at 0 B takes the whole change "
                f"({_g(row['peak_B_g'])} of its {row['limit_B_g']:g} g limit)")
    if which == "high" and s == 1.0:
        return (f"share cannot go above 1: at 1 A takes the whole change "
                f"({_g(row['peak_A_g'])} of its {row['limit_A_g']:g} g limit)")
    return f"the sweep {'starts' if which == 'low' else 'ends'} at {s:g}"


def _g(x):
    return "-" if x is None else f"{x:.2f} g"


class FeasibilityResult:
    """Outcome of :func:`feasibility` (SciPy's vocabulary plus the numbers).

    Attributes
    ----------
    success : bool
        Some share designs and validates.
    status : str
        ``"feasible"`` or ``"infeasible"``.
    message : str
        The one-line answer: the interval(s) and why each end is an end.
    intervals : list of [lo, hi]
        Feasible intervals of share; both ends design and validate, and a share ``tol``
        outside an end (within the swept range) does not.
    ends : list of dict
        For each interval: the reasons at its low and high end.
    rows : list of dict
        The sweep table (:data:`ROW_FIELDS`), in share order.
    evaluations : int
        Designs run, sweep and bisection.
    """

    def __init__(self, *, intervals, ends, rows, message, evaluations, shares, results=()):
        self.results = list(results)  # the grid's DesignResults, in share order
        self.intervals = intervals
        self.ends = ends
        self.rows = rows
        self.message = message
        self.evaluations = evaluations
        self.shares = shares
        self.success = bool(intervals)
        self.status = "feasible" if intervals else "infeasible"

    @property
    def exit_code(self):
        return 0 if self.success else 1

    def as_dict(self):
        return {
            "schema": "designer.feasibility/1",
            "success": self.success,
            "status": self.status,
            "message": self.message,
            "feasible_intervals": [list(iv) for iv in self.intervals],
            "ends": self.ends,
            "shares": {"start": self.shares[0], "stop": self.shares[-1], "count": len(self.shares)},
            "evaluations": self.evaluations,
            "rows": self.rows,
        }


def feasibility(scenario, *, shares=None, tol=TOL, program=None, progress=None):
    """Sweep A's share and find the feasible interval(s) by bisection.

    Parameters
    ----------
    scenario : Scenario
    shares : sequence of float, optional
        The grid, increasing, in [0, 1]; default ``share_grid()`` (step 0.01).
    tol : float
        Bisection tolerance on the interval ends.
    program : GainProgram, optional
    progress : callable, optional
        Called as ``progress(done, total)`` after each grid design.

    Returns
    -------
    FeasibilityResult
    """
    from designer.nlp import GainProgram

    if not tol > 0:
        raise ValueError(f"`tol` must be > 0, got {tol!r}")
    program = program or GainProgram.shared()
    shares = list(share_grid() if shares is None else shares)
    if not shares or any(b <= a for a, b in zip(shares, shares[1:], strict=False)):
        raise ValueError("`shares` must be a non-empty increasing sequence")
    results = []
    warm = None
    for i, s in enumerate(shares):
        # with N or b1 free, each share starts from the last one designed (IPOPT primal and
        # dual values; no continuation: measured 34.6 s -> 7.2 s on the paper encounter); the
        # re-aiming starts afresh, as the bisection's designs and `designer design` do
        results.append(_design(scenario, s, program, warm))
        if results[-1].warm is not None:
            warm = replace(results[-1].warm, aim_correction_rad=0.0)
        if progress is not None:
            progress(i + 1, len(shares))
    rows = [row_of(s, r) for s, r in zip(shares, results, strict=True)]
    ok = [r.success for r in results]
    evaluations = len(shares)
    intervals, ends = [], []
    i = 0
    while i < len(shares):
        if not ok[i]:
            i += 1
            continue
        j = i
        while j + 1 < len(shares) and ok[j + 1]:
            j += 1
        # low end
        if i == 0:
            lo, low_reason = shares[0], _range_end(rows[0], "low")
        else:
            lo, bad, bad_r, n = _bisect(scenario, shares[i], shares[i - 1], program, tol)
            evaluations += n
            low_reason = _end_reason(bad_r, "below", lo)
        if j == len(shares) - 1:
            hi, high_reason = shares[-1], _range_end(rows[-1], "high")
        else:
            hi, bad, bad_r, n = _bisect(scenario, shares[j], shares[j + 1], program, tol)
            evaluations += n
            high_reason = _end_reason(bad_r, "above", hi)
        intervals.append([round(lo, 6), round(hi, 6)])
        ends.append({"low": low_reason, "high": high_reason})
        i = j + 1
    if intervals:
        text = " and ".join(f"[{lo:.4g}, {hi:.4g}]" for lo, hi in intervals)
        why = "; ".join(f"{e['low']}; {e['high']}" for e in ends)
        message = f"feasible for share in {text}; {why}"
    else:
        reasons = sorted({r["binding"] for r in rows if r["binding"]})
        message = (f"no share in [{shares[0]:g}, {shares[-1]:g}] designs and validates"
                   + (f"; e.g. {reasons[0]}" if reasons else ""))
    return FeasibilityResult(intervals=intervals, ends=ends, rows=rows, message=message,
                             evaluations=evaluations, shares=shares, results=results)


# ---------------------------------------------------------------- allocation rules
def comprehensive_index(data, weights):
    """The comprehensive index of a design result (issue 3, section 2).

    ``sum_i (w_peak * peak_i/limit_i + w_energy * energy_i + w_time * t_reach_i)`` over both
    UAVs; ``inf`` for a design that did not succeed.
    """
    if not data.get("success"):
        return math.inf
    total = 0.0
    for u in data["uavs"]:
        if u.get("gains") is None:  # no conflict: nobody manoeuvres
            continue
        total += weights["peak"] * u["peak_overload_g"] / u["max_overload_g"]
        total += weights["energy"] * (u.get("energy_g2s") or 0.0)
        total += weights["time"] * (u.get("t_reach_s") or 0.0)
    return float(total)


def _minimise(scenario, lo, hi, weights, program, tol):
    """Bounded scalar minimisation of the index over [lo, hi]: (share, index, evaluations)."""
    from scipy.optimize import minimize_scalar

    cache = {}

    def f(s):
        key = round(float(s), 9)
        if key not in cache:
            r = _design(scenario, key, program)
            v = comprehensive_index(r.data, weights)
            cache[key] = v if math.isfinite(v) else PENALTY
        return cache[key]

    if hi - lo <= tol:
        s = 0.5 * (lo + hi)
        return s, f(s), len(cache)
    res = minimize_scalar(f, bounds=(lo, hi), method="bounded", options={"xatol": tol})
    best = min(cache.items(), key=lambda kv: (kv[1], kv[0]))
    for end in (lo, hi):  # the bounded method never evaluates the ends themselves
        if f(end) < best[1]:
            best = (end, f(end))
    del res
    return best[0], best[1], len(cache)


def choose_share(scenario, *, program=None):
    """The share that ``[allocation] rule`` asks for, checked against feasibility.

    Parameters
    ----------
    scenario : Scenario
        ``scenario.allocation.rule`` is ``"importance"`` or ``"optimal"``.
    program : GainProgram, optional

    Returns
    -------
    share : float or None
        None when no feasible share exists (or the importance share is infeasible).
    info : dict
        Merged into the result's ``allocation`` entry: ``rule``, ``chosen_share``, and for
        ``importance`` the weights and ``importance_share``; for ``optimal``
        ``index_weights``, ``index_value`` and ``feasible_intervals``; ``message`` always.
    """
    from designer.nlp import GainProgram

    program = program or GainProgram.shared()
    rule = scenario.allocation.rule
    ua, ub = scenario.uavs
    if rule == "share":
        s = scenario.allocation.share
        return s, {"rule": rule, "chosen_share": s, "message": "share as given"}
    if rule == "importance":
        s = ub.importance / (ua.importance + ub.importance)
        info = {"rule": rule, "importance": [ua.importance, ub.importance],
                "importance_share": s}
        r = _design(scenario, s, program)
        if r.success:
            info.update(chosen_share=s, message=(
                f"share {s:.4g} from importance {ua.importance:g} ({ua.name}) and "
                f"{ub.importance:g} ({ub.name}): the more important UAV manoeuvres less"))
            return s, info
        feas = feasibility(scenario, shares=share_grid(step=RULE_GRID_STEP), program=program)
        info.update(chosen_share=None, feasible_intervals=feas.intervals, message=(
            f"the importance share {s:.4g} ({ua.name} {ua.importance:g}, {ub.name} "
            f"{ub.importance:g}) is infeasible: {r.message}; {feas.message}"))
        return None, info
    if rule != "optimal":
        raise ValueError(f"`rule` must be 'share', 'importance' or 'optimal', got {rule!r}")
    weights = {k: scenario.allocation.weight(k) for k in ("peak", "energy", "time")}
    feas = feasibility(scenario, shares=share_grid(step=RULE_GRID_STEP), program=program)
    info = {"rule": rule, "index_weights": weights, "feasible_intervals": feas.intervals}
    if not feas.success:
        info.update(chosen_share=None, index_value=None,
                    message=f"no feasible share to optimise over: {feas.message}")
        return None, info
    # the grid's best feasible share brackets the minimum (the index need not be unimodal
    # over a whole interval); refine inside its neighbours, clipped to its interval
    grid_index = []
    for r, s in zip(feas.results, feas.shares, strict=True):
        if r.success:
            grid_index.append((comprehensive_index(r.data, weights), s))
    best_v, best_s = min(grid_index)
    iv = next(iv for iv in feas.intervals if iv[0] - 1e-9 <= best_s <= iv[1] + 1e-9)
    lo = max(iv[0], best_s - RULE_GRID_STEP)
    hi = min(iv[1], best_s + RULE_GRID_STEP)
    s, v, n = _minimise(scenario, lo, hi, weights, program, TOL)
    if best_v <= v:
        s, v = best_s, best_v
    info.update(chosen_share=float(s), index_value=float(v), evaluations=feas.evaluations + n,
                message=(f"share {s:.4g} minimises the index {_index_text(weights)} = {v:.4g} "
                         f"over {' and '.join(f'[{a:.4g}, {b:.4g}]' for a, b in feas.intervals)}"))
    return float(s), info


def _index_text(w):
    parts = []
    for key, text in (("peak", "peak/limit"), ("energy", "energy_g2s"), ("time", "t_reach_s")):
        if w[key] > 0:
            parts.append(text if w[key] == 1 else f"{w[key]:g}*{text}")
    return "sum(" + " + ".join(parts) + ")"


# ---------------------------------------------------------------- output
def rows_csv(rows):
    """The sweep table as CSV text (empty cells for missing numbers)."""
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(ROW_FIELDS)
    for r in rows:
        w.writerow(["" if r[k] is None else (repr(r[k]) if isinstance(r[k], float) else r[k])
                    for k in ROW_FIELDS])
    return buf.getvalue()


def rows_text(rows):
    """The sweep table for a terminal."""
    def f(x, spec):
        return "-" if x is None else format(x, spec)

    lines = [f"{'share':>7} {'ok':>3} {'peak A':>7} {'lim A':>6} {'peak B':>7} {'lim B':>6} "
             f"{'t_A (s)':>8} {'t_B (s)':>8} {'tang.err':>9}  binding"]
    for r in rows:
        lines.append(
            f"{r['share']:>7.4f} {'yes' if r['success'] else 'no':>3} {f(r['peak_A_g'], '.3f'):>7} "
            f"{f(r['limit_A_g'], 'g'):>6} {f(r['peak_B_g'], '.3f'):>7} {f(r['limit_B_g'], 'g'):>6} "
            f"{f(r['t_reach_A_s'], '.3f'):>8} {f(r['t_reach_B_s'], '.3f'):>8} "
            f"{f(r['tangency_error'], '+.5f'):>9}  {r['binding']}")
    return "\n".join(lines)


def parse_shares(text):
    """``START:STOP:STEP`` into the grid; ScenarioError (exit 2) when malformed."""
    from designer.scenario import ScenarioError

    parts = text.split(":")
    if len(parts) != 3:
        raise ScenarioError(f"--shares: expected START:STOP:STEP, got {text!r}")
    try:
        start, stop, step = (float(p) for p in parts)
    except ValueError:
        raise ScenarioError(f"--shares: expected three numbers START:STOP:STEP, got {text!r}") from None
    try:
        return share_grid(start, stop, step)
    except ValueError as exc:
        raise ScenarioError(f"--shares: {exc}") from None


def _cmd(args):
    from designer.io import dumps, write_atomic
    from designer.scenario import Scenario, ScenarioError

    scenario = Scenario.from_toml(args.scenario)
    shares = parse_shares(args.shares)
    if args.out and not args.out.lower().endswith((".json", ".csv")):
        raise ScenarioError(f"--out: must end in .json or .csv, got {args.out!r}")
    if not args.tol > 0:
        raise ScenarioError(f"--tol: must be > 0, got {args.tol!r}")
    if args.plot and not args.plot.lower().endswith((".png", ".svg", ".pdf")):
        raise ScenarioError(f"--plot: must end in .png, .svg or .pdf, got {args.plot!r}")
    progress = None
    if not args.quiet and sys.stderr.isatty():
        def progress(done, total):
            print(f"\rdesigning share {done}/{total}", end="" if done < total else "\n",
                  file=sys.stderr, flush=True)
    result = feasibility(scenario, shares=shares, tol=args.tol, progress=progress)
    if not args.quiet:
        print(rows_text(result.rows))
    print(result.message)
    if args.out:
        text = rows_csv(result.rows) if args.out.lower().endswith(".csv") else dumps(result.as_dict())
        write_atomic(args.out, text)
        if not args.quiet:
            print(f"written to {args.out}")
    if args.plot:
        from designer.plots import plot_feasibility, save_atomic

        fig, _ = plot_feasibility(result.as_dict(), name=scenario.name)
        save_atomic(fig, args.plot)
        if not args.quiet:
            print(f"figure written to {args.plot}")
    return result.exit_code


def register(subparsers):
    """Add ``designer feasibility`` to the command line."""
    p = subparsers.add_parser(
        "feasibility", help="sweep A's share of the velocity change; report the feasible interval(s)")
    p.add_argument("scenario", help="scenario file (TOML, CONTRACT.md section 1)")
    p.add_argument("--shares", default="0:1:0.01", metavar="START:STOP:STEP",
                   help="the share grid (default 0:1:0.01); interval ends are then bisected")
    p.add_argument("--tol", type=float, default=TOL, help="bisection tolerance (default 1e-3)")
    p.add_argument("--out", help="write the sweep: .json (intervals, ends, rows) or .csv (rows)")
    p.add_argument("--plot", metavar="FILE",
                   help="draw each UAV's peak overload against the share, limits and feasible "
                        "interval(s) shaded (.png, .svg or .pdf)")
    p.add_argument("--quiet", action="store_true", help="print only the one-line answer")
    p.set_defaults(func=_cmd)


__all__ = ["FeasibilityResult", "choose_share", "comprehensive_index", "feasibility",
           "share_grid", "register"]
