"""Which splits of the velocity change are flyable (issue 3).

``feasibility`` sweeps A's share of the relative-velocity change (paper, section 3, eqs. (7),
(11)) over a grid, runs the real design (IPOPT + forward validation) at every share, and finds
the ends of each feasible interval by bisection on the design's own success, to ``tol``
(1e-3 by default). Each end is explained by the design just outside it (the failing UAV's
message, e.g. "UAV A needs 3.00 g for share 0.542; its limit is 3 g").

The allocation rules that choose a share with these sweeps are :mod:`designer.sweeps.rules`.

Notes
-----
Feasibility is found on a grid, then refined at every change of the outcome between two grid
neighbours. An infeasible island narrower than the grid step, or a feasible one, is not seen;
the default step 0.01 is far below the width of any island met on the paper's encounters.
"""

import csv
import enum
import io
import math
from dataclasses import dataclass, fields, replace

from designer.gains import codec
from designer.gains.codec import Codec, computed, entry
from designer.gains.encounter import design_pair
from designer.gains.result import DesignResult, Status
from designer.solver.program import GainProgram
from designer.sweeps import interrupts
from models.law import OVERLOAD_MARGIN

#: Bisection tolerance on the interval ends (issue 3: 1e-3).
TOL = 1e-3

#: Schema of the sweep's JSON (``designer feasibility --out F.json``).
SCHEMA = "designer.feasibility/1"


class FeasibilityStatus(enum.StrEnum):
    """The outcome of a sweep (``status`` of :class:`FeasibilityResult`)."""

    FEASIBLE = "feasible"
    INFEASIBLE = "infeasible"


@dataclass(frozen=True, kw_only=True)
class FeasibilityRow:
    """One row of the sweep table (the JSON's ``rows[]`` and the CSV's columns, in order);
    the rows themselves are plain dicts with these keys."""

    share: float = entry()
    success: bool = entry()
    status: Status = entry()
    peak_A_g: float | None = entry(unit="g")
    limit_A_g: float = entry(unit="g")
    peak_B_g: float | None = entry(unit="g")
    limit_B_g: float = entry(unit="g")
    needed_A_g: float | None = entry(unit="g", doc="the least peak A would need for its share")
    needed_B_g: float | None = entry(unit="g")
    t_reach_A_s: float | None = entry(unit="s")
    t_reach_B_s: float | None = entry(unit="s")
    tangency_error: float | None = entry()
    binding: str = entry(doc="what stopped the design (empty when it succeeded)")


@dataclass(frozen=True, kw_only=True)
class IntervalEnds:
    """Why a feasible interval ends where it does (``ends[]``; plain dicts with these keys)."""

    low: str = entry()
    high: str = entry()


ROW_FIELDS = tuple(f.name for f in fields(FeasibilityRow))


# ---------------------------------------------------------------- one share
def design_at(scenario, share, program, warm=None):
    """The avoidance design (no phase 2) at one share."""
    result = design_pair(scenario, share=float(share), program=program, phase2=False,
                         warm=warm)
    interrupts.check()  # a design run while an interrupt was pending is not kept
    return result


# ---------------------------------------------------------------- the g a UAV needs
#: Decimals of a needed limit (rounded up, so that the figure given is one that designs).
NEED_DECIMALS = 4
#: Limit given to the other UAVs while one UAV's need is found (their limits do not bind).
_LIFTED_G = 1e9


def _ceil(x, decimals=NEED_DECIMALS):
    k = 10.0 ** decimals
    return math.ceil(x * k - 1e-6) / k


def g_text(x):
    """A limit in g with the decimals it needs: 3.0004, 6.27, 3."""
    return f"{x:.{NEED_DECIMALS}f}".rstrip("0").rstrip(".")


def needs_text(name, share, needed_g, limit_g):
    """'UAV A needs 3.0004 g for share 0.55 (limit 3 g)': ``needed_g`` is the least
    max_overload_g at which the design of this share is accepted."""
    return f"UAV {name} needs {g_text(needed_g)} g for share {share:.4g} (limit {limit_g:g} g)"


def _with_limits(scenario, limits):
    uavs = tuple(u if i not in limits else replace(u, max_overload_g=limits[i])
                 for i, u in enumerate(scenario.uavs))
    return replace(scenario, uavs=uavs)


def accepted_limit(scenario, share, index, program, *, start_g, lifted=(), attempts=8):
    """The least ``max_overload_g`` (rounded up to 1e-4 g) of UAV ``index`` at which the
    design of ``share`` gives it gains, re-aiming included; None when no limit does.

    The figure the solver reports when a limit binds is the peak of the first round, before
    the aim is re-aimed: a wider tangent then needs more. Here the design is run with the
    limit at the figure (plus the margin designs keep, :data:`models.law.OVERLOAD_MARGIN`),
    raised to what the round that failed needed, until it designs (with the minimum-peak
    objective the limit is only compared with, so each run goes one round further). The
    UAVs in ``lifted`` have their limits lifted meanwhile (they bind on their own).
    """
    limit = _ceil(start_g / (1.0 - OVERLOAD_MARGIN))
    for _ in range(attempts):
        trial = _with_limits(scenario, {index: limit, **dict.fromkeys(lifted, _LIFTED_G)})
        u = design_at(trial, share, program).uavs[index]
        if u.gains is not None:
            return limit
        if u.needed_overload_g is None:
            return None
        limit = max(_ceil(limit * (1.0 + 1e-4)),
                    _ceil(u.needed_overload_g / (1.0 - OVERLOAD_MARGIN)))
    return None


def accepted_needs(scenario, result, program):
    """``result`` (infeasible on an overload limit) with each bound UAV's need replaced by
    :func:`accepted_limit`: ``needed_overload_g`` and the messages then give a limit the
    designer accepts ("UAV A needs 3.0004 g for share 0.55 (limit 3 g)")."""
    share = result.allocation.share if result.allocation is not None else None
    bound = [i for i, u in enumerate(result.uavs)
             if u.gains is None and u.needed_overload_g is not None]
    if share is None or not bound:
        return result
    uavs = list(result.uavs)
    for i in bound:
        u = uavs[i]
        need = accepted_limit(scenario, share, i, program, start_g=u.needed_overload_g,
                              lifted=[j for j in bound if j != i])
        if need is None:
            continue
        own = share if i == 0 else 1.0 - share
        text = needs_text(u.name, own, need, u.max_overload_g)
        solver = None if u.solver is None else replace(u.solver, message=text)
        uavs[i] = replace(u, needed_overload_g=need, message=text, solver=solver)
    message = "; ".join(u.message for u in uavs if u.gains is None and u.message)
    out = replace(result, uavs=tuple(uavs), message=message or result.message)
    out.warm = result.warm
    return out


def binding(result: DesignResult):
    """(UAV entry, message) of what stopped a failed design; (None, message) otherwise."""
    for u in result.uavs:
        if u.message and u.gains is None:
            return u, u.message
    return None, result.message


def row_of(share, result: DesignResult):
    """One row of the sweep table from a design result."""
    ua, ub = result.uavs
    val = result.validation
    return {
        "share": float(share),
        "success": bool(result.success),
        "status": str(result.status),
        "peak_A_g": ua.peak_overload_g,
        "limit_A_g": ua.max_overload_g,
        "peak_B_g": ub.peak_overload_g,
        "limit_B_g": ub.max_overload_g,
        # the least peak a UAV would need for its share, where its limit binds
        "needed_A_g": ua.needed_overload_g,
        "needed_B_g": ub.needed_overload_g,
        "t_reach_A_s": ua.t_reach_s,
        "t_reach_B_s": ub.t_reach_s,
        "tangency_error": None if val is None or not val.success else val.tangency_error,
        "binding": "" if result.success else binding(result)[1] or result.message,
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
        r = design_at(scenario, mid, program)
        n += 1
        if r.success:
            good = mid
        else:
            bad, bad_result = mid, r
    if bad_result is None:
        bad_result = design_at(scenario, bad, program)
        n += 1
    if bad_result.status is Status.INFEASIBLE:
        bad_result = accepted_needs(scenario, bad_result, program)
    return good, bad, bad_result, n


def _end_reason(result, side, share):
    """'above 0.5406 A's 3 g limit binds (UAV A needs 3.0004 g for share 0.5413 (limit 3 g))'.

    ``result`` has been through :func:`accepted_needs`: the figure designs.
    """
    u, msg = binding(result)
    if result.status is Status.INFEASIBLE and u is not None and u.needed_overload_g is not None:
        return f"{side} {share:.4g} {u.name}'s {u.max_overload_g:g} g limit binds ({msg})"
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


def _shares_summary(obj, reproducible):
    return {"start": obj.shares[0], "stop": obj.shares[-1], "count": len(obj.shares)}


_SHARES = codec.Raw({"type": "object", "required": ["start", "stop", "count"], "properties": {
    "start": {"type": "number"}, "stop": {"type": "number"}, "count": {"type": "integer"}}})


@dataclass(kw_only=True)
class FeasibilityResult(Codec):
    """Outcome of :func:`feasibility` (SciPy's vocabulary plus the numbers); its JSON is
    ``designer feasibility --out F.json`` (schema designer.feasibility/1).

    Attributes
    ----------
    success : bool
        Some share designs and validates.
    status : FeasibilityStatus
        ``"feasible"`` or ``"infeasible"``.
    message : str
        The one-line answer: the interval(s) and why each end is an end.
    intervals : list of [lo, hi]
        Feasible intervals of share; both ends design and validate, and a share ``tol``
        outside an end (within the swept range) does not.
    ends : list of dict
        For each interval: the reasons at its low and high end (:class:`IntervalEnds`).
    rows : list of dict
        The sweep table (:class:`FeasibilityRow`, :data:`ROW_FIELDS`), in share order.
    evaluations : int
        Designs run, sweep and bisection.
    shares : list of float
        The grid swept (written as its start, stop and count).
    results : list of DesignResult
        The grid's designs, in share order (not written).
    """

    schema_key: str = computed("schema", lambda obj, reproducible: SCHEMA)
    success_key: bool = computed("success", "success", value_type=bool)
    status_key: str = computed("status", "status", form=codec.Enum(FeasibilityStatus))
    message: str = entry()
    intervals: list = entry(key="feasible_intervals", form=codec.Listed(
        codec.Listed(as_tuple=False), as_tuple=False))
    ends: list = entry(form=codec.Listed(codec.Mapping(IntervalEnds), as_tuple=False))
    shares_key: dict = computed("shares", _shares_summary, form=_SHARES)
    evaluations: int = entry()
    rows: list = entry(form=codec.Listed(codec.Mapping(FeasibilityRow), as_tuple=False))
    shares: list = ()
    results: list = ()

    @property
    def success(self):
        return bool(self.intervals)

    @property
    def status(self):
        return FeasibilityStatus.FEASIBLE if self.intervals else FeasibilityStatus.INFEASIBLE

    @property
    def exit_code(self):
        return 0 if self.success else 1

    def to_csv(self):
        """The sweep table as CSV text (empty cells for missing numbers)."""
        buf = io.StringIO()
        w = csv.writer(buf, lineterminator="\n")
        w.writerow(ROW_FIELDS)
        for r in self.rows:
            w.writerow(["" if r[k] is None else (repr(r[k]) if isinstance(r[k], float) else r[k])
                        for k in ROW_FIELDS])
        return buf.getvalue()


def _intervals(scenario, shares, ok, rows, program, tol):
    """The feasible intervals of a swept grid, each end bisected where the outcome changes.

    Returns (intervals, ends with their reasons, designs run by the bisections).
    """
    intervals, ends, evaluations = [], [], 0
    i = 0
    while i < len(shares):
        if not ok[i]:
            i += 1
            continue
        j = i
        while j + 1 < len(shares) and ok[j + 1]:
            j += 1
        if i == 0:
            lo, low_reason = shares[0], _range_end(rows[0], "low")
        else:
            lo, _, bad_r, n = _bisect(scenario, shares[i], shares[i - 1], program, tol)
            evaluations += n
            low_reason = _end_reason(bad_r, "below", lo)
        if j == len(shares) - 1:
            hi, high_reason = shares[-1], _range_end(rows[-1], "high")
        else:
            hi, _, bad_r, n = _bisect(scenario, shares[j], shares[j + 1], program, tol)
            evaluations += n
            high_reason = _end_reason(bad_r, "above", hi)
        intervals.append([round(lo, 6), round(hi, 6)])
        ends.append({"low": low_reason, "high": high_reason})
        i = j + 1
    return intervals, ends, evaluations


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
        results.append(design_at(scenario, s, program, warm))
        if results[-1].warm is not None:
            warm = replace(results[-1].warm, aim_correction_rad=0.0)
        if progress is not None:
            progress(i + 1, len(shares))
    rows = [row_of(s, r) for s, r in zip(shares, results, strict=True)]
    intervals, ends, n = _intervals(scenario, shares, [r.success for r in results], rows,
                                    program, tol)
    evaluations = len(shares) + n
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


#: The committed schema file of the sweep's JSON (docs/schemas/).
SCHEMA_FILE = "feasibility.json"


def feasibility_schema():
    """The JSON Schema of ``designer feasibility --out F.json``, from the declaration of
    :class:`FeasibilityResult` (:func:`designer.gains.codec.json_schema`)."""
    return codec.json_schema(FeasibilityResult, schema_id=f"designer/{SCHEMA_FILE}",
                             title="designer feasibility sweep", fix={"schema": {"const": SCHEMA}})
