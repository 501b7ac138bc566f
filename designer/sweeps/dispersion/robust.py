"""Robust design: ``[design] loss_probability = p`` (CONTRACT.md section 8,
docs/dispersion.md).

The scenario is designed with every radius times (1 + m) by the designer's own entry point
(:func:`designer.sweeps.rules.design`: pairs and fleets alike), and the design flown under
the scenario's ``[uncertainty]`` with ``dispersion_runs`` runs, always from the same seed
(common random numbers: each margin meets the same draws). The smallest margin whose upper
95 % Clopper-Pearson bound of the loss probability is at most p is found by doubling, then
bisection. A campaign stops early once its losses exceed what p allows at the full count
(the decision is then certain). When the widest margin the g-limits allow does not reach p,
the result is infeasible and says what it would need.

The result keeps the scenario's ``radius_m`` and ``required_separation_m``; its tangency
errors are measured against them; ``passed`` judges the margin's band (the validation of
the widened design); ``margin`` holds m, the runs, the margins tried, and the cost (peak
overload, path, time) against the design without margin; ``dispersion`` the campaign's
summary at m.
"""

import sys
from dataclasses import replace

from designer.gains.result import DesignResult, Status
from designer.sweeps.dispersion.campaign import (
    clopper_pearson,
    fly_campaign,
    interval,
    job_of,
    summarise,
)
from designer.sweeps.rules import design

#: The first margin tried after m = 0, the largest, and the bisection's resolution.
FIRST_MARGIN, MOST_MARGIN, RESOLUTION = 0.01, 2.0, 0.0025
#: The seed of every campaign of a robust design (common random numbers).
SEED = 0


def widened(scenario, m, *, timing=True):
    """The scenario with every radius times (1 + m). A fleet keeps its uncertainty (with
    ``timing``): its joint allocation then keeps every pair clear over the declared speed and
    wind spread (:func:`designer.gains.fleet.timing_spread`); a pair's design, and a fleet's
    without ``timing``, is plain."""
    keep = timing and scenario.is_fleet
    return replace(scenario, uavs=tuple(replace(u, radius_m=u.radius_m * (1.0 + m))
                                        for u in scenario.uavs),
                   uncertainty=scenario.uncertainty if keep else None)


def most_losses(runs, p):
    """The most losses of ``runs`` runs whose upper 95 % bound is at most p (-1: none)."""
    lo, hi = -1, runs
    while hi - lo > 1:  # the bound grows with k
        mid = (lo + hi) // 2
        if clopper_pearson(mid, runs)[1] <= p:
            lo = mid
        else:
            hi = mid
    return lo


def _losses(result, scenario, unc, runs, k_max, workers, progress):
    """(losses, runs flown) of ``result`` under ``unc``, judged on the scenario's radii,
    stopped once the losses exceed k_max."""
    import numpy as np

    job = job_of(result, unc, SEED)
    radii = {u.name: u.radius_m for u in scenario.uavs}
    names = [p.name for p in job.plans]
    pairs = [(i, j) for i in range(len(names)) for j in range(i + 1, len(names))]
    req = np.array([radii[names[i]] + radii[names[j]] for i, j in pairs])[:, None]

    def lost(ans):
        return int(np.sum(np.any(ans["min_sep"] < req, axis=0)))

    def stop(got):
        return sum(lost(a) for a in got.values()) > k_max

    answers = fly_campaign(job, runs, workers=workers, progress=progress, stop=stop)
    return (sum(lost(a) for a in answers), sum(a["min_sep"].shape[1] for a in answers),
            (job, answers))


def robust_design(scenario, *, workers=1, progress=False):
    """The robust design of ``scenario`` (its ``uncertainty`` declares p and the runs)."""
    unc = scenario.uncertainty
    p, runs = unc.loss_probability, unc.dispersion_runs
    k_max = most_losses(runs, p)
    # the design without margin (a fleet's without the timing rows too): what the costs are
    # measured against
    nominal = design(widened(scenario, 0.0, timing=False), exact_needs=True)
    tried = []
    flown = {}  # margin -> its campaign (the accepted one is summarised, not flown again)
    same = widened(scenario, 0.0).uncertainty is None  # m = 0 is the nominal design

    def attempt(m):
        res = (nominal if m == 0.0 and same
               else design(widened(scenario, m), exact_needs=True))
        if not res.success:
            tried.append({"margin": m, "designed": False, "message": res.message})
            return res, False
        k, n, flown[m] = _losses(res, scenario, unc, runs, k_max, workers, progress)
        tried.append({"margin": m, "designed": True, "runs": n, **interval(k, n),
                      "complete": n == runs})
        if progress:
            t = tried[-1]
            print(f"robust design: margin {100 * m:.3g} %: {k} losses in {n} runs "
                  f"(95 % up to {100 * t['high']:.3g} %)", file=sys.stderr)
        return res, k <= k_max and n == runs

    if not nominal.success:
        return nominal
    if k_max < 0:
        return _infeasible(nominal, scenario, p, runs, tried,
                           f"{runs} runs cannot show a loss probability of at most {p:g} at "
                           "95 % confidence (even with no loss the upper bound is "
                           f"{clopper_pearson(0, runs)[1]:.2g}); raise dispersion_runs")
    res, ok = attempt(0.0)
    if not res.success:  # a fleet's timing-robust design (m = 0) cannot be made
        return _infeasible(nominal, scenario, p, runs, tried,
                           "the allocation that keeps every pair clear over the declared "
                           f"speed and wind spread cannot be designed: {res.message}",
                           timing=res)
    if ok:
        return _relabel(res, nominal, scenario, 0.0, unc, tried, flown[0.0])
    lo, m = 0.0, FIRST_MARGIN
    hi = hi_res = None
    while m <= MOST_MARGIN:
        res, ok = attempt(m)
        if ok:
            hi, hi_res = m, res
            break
        if not res.success:
            return _infeasible(nominal, scenario, p, runs, tried,
                               f"at margin {100 * lo:.3g} % the loss bound is above {p:g} and "
                               f"margin {100 * m:.3g} % cannot be designed: {res.message}",
                               widest=lo)
        lo, m = m, 2.0 * m
    if hi is None:
        return _infeasible(nominal, scenario, p, runs, tried,
                           f"no margin up to {100 * MOST_MARGIN:g} % keeps the loss bound "
                           f"within {p:g}")
    while hi - lo > RESOLUTION:
        mid = 0.5 * (lo + hi)
        res, ok = attempt(mid)
        if ok:
            hi, hi_res = mid, res
        elif res.success:
            lo = mid
        else:  # not designable in between: the next wider one stands
            lo = mid
    return _relabel(hi_res, nominal, scenario, hi, unc, tried, flown[hi])


def _costs(res, nominal):
    out = {}
    for u, u0 in zip(res.uavs, nominal.uavs, strict=True):
        p2, q2 = getattr(u, "phase2", None), getattr(u0, "phase2", None)
        peak = max(u.peak_overload_g or 0.0, (p2.peak_overload_g or 0.0) if p2 else 0.0)
        peak0 = max(u0.peak_overload_g or 0.0, (q2.peak_overload_g or 0.0) if q2 else 0.0)
        row = {"peak_overload_g": peak, "peak_overload_increase_g": peak - peak0}
        if p2 is not None and q2 is not None and p2.designed and q2.designed:
            row["path_increase_m"] = p2.path_length_m - q2.path_length_m
            row["arrival_delay_s"] = p2.closest_time_s - q2.closest_time_s
        elif u.t_reach_s and u0.t_reach_s:
            row["t_reach_increase_s"] = u.t_reach_s - u0.t_reach_s
        out[u.name] = row
    return out


def _relabel(res, nominal, scenario, m, unc, tried, campaign):
    """The widened design written against the scenario's radii, with ``margin`` and
    ``dispersion`` (the summary of its ``campaign``: (job, answers))."""
    radii = {u.name: u.radius_m for u in scenario.uavs}
    job, answers = campaign
    data, _, _ = summarise(res, unc, job, answers, unc.dispersion_runs, SEED, radii)
    uavs = tuple(replace(u, radius_m=radii[u.name]) for u in res.uavs)
    margin = {"margin": m, "loss_probability": unc.loss_probability,
              "dispersion_runs": unc.dispersion_runs, "seed": SEED,
              "designed_radii_m": {u.name: u.radius_m for u in res.uavs},
              "passed_judges": "the margin's band (the validation of the widened design)",
              "cost": _costs(res, nominal), "tried": tried}
    out = replace(res, uavs=uavs, margin=margin, dispersion=data)
    if isinstance(res, DesignResult):
        req = radii[uavs[0].name] + radii[uavs[1].name]
        # the judgement at t0 is the scenario's (its radii, its cone), not the widened one's
        # (review: required_separation_m carried the margin)
        out = replace(out, conflict=nominal.conflict)
        v = res.validation
        if v is not None and v.min_separation_m is not None:
            out = replace(out, validation=replace(
                v, required_separation_m=req, tangency_error=v.min_separation_m / req - 1.0))
        w = res.whole_flight
        if w is not None and w.min_separation_m is not None:
            e2 = (None if w.phase2_min_separation_m is None
                  else w.phase2_min_separation_m / req - 1.0)
            out = replace(out, whole_flight=replace(
                w, required_separation_m=req, tangency_error=w.min_separation_m / req - 1.0,
                phase2_tangency_error=e2))
    else:
        pairs = []
        for pr in res.pairs:
            req = radii[pr.uavs[0]] + radii[pr.uavs[1]]
            e = None if pr.min_separation_m is None else pr.min_separation_m / req - 1.0
            pairs.append(replace(pr, required_separation_m=req, tangency_error=e))
        out = replace(out, pairs=tuple(pairs))
    out.message = (f"{res.message}; robust: aim margin {100 * m:.2f} % keeps the loss of "
                   f"separation at most {unc.loss_probability:g} (95 % upper bound "
                   f"{data['loss_probability']['high']:.3g} over {unc.dispersion_runs} runs)")
    if hasattr(res, "warm"):
        out.warm = res.warm
    return out


def _infeasible(nominal, scenario, p, runs, tried, why, widest=None, timing=None):
    """The nominal design marked infeasible with the reason; ``timing``: a fleet's
    timing-robust design that failed (its records, which say which UAV needs what, kept)."""
    base = nominal if timing is None or not timing.uavs else timing
    out = replace(base, status=Status.INFEASIBLE,
                  message=f"robust design infeasible: {why}",
                  margin={"margin": None, "loss_probability": p, "dispersion_runs": runs,
                          "seed": SEED, "widest_designable_margin": widest, "tried": tried,
                          "reason": why})
    if hasattr(base, "warm"):
        out.warm = base.warm
    return out
