"""A dispersion campaign: N seeded runs of a design flown in chunks (here, on worker
processes or on Dask), and its statistics as schema ``designer.dispersion/1``
(CONTRACT.md section 8, docs/dispersion.md).

The runs are split in chunks of :data:`CHUNK` runs; chunk k draws from
``SeedSequence([seed, k])`` whoever flies it, and the chunks are put together in their order,
so the file is the same whatever the number of workers or the scheduler.
"""

import os
import sys
from dataclasses import dataclass

import numpy as np

from designer.flight.dispersion import fly_runs
from designer.sweeps.dispersion.plan import nominal_of, plans_of

SCHEMA = "designer.dispersion/1"
#: Runs per chunk (the unit of seeding and of work).
CHUNK = 500
#: Flown paths kept for the fan figure (from chunk 0).
KEPT_PATHS = 40
QUANTILES = ("0.001", "0.01", "0.5")
PEAK_QUANTILES = ("0.5", "0.99")
CONFIDENCE = 0.95


def clopper_pearson(k, n, confidence=CONFIDENCE):
    """The two-sided Clopper-Pearson interval (low, high) of a binomial proportion k/n."""
    from scipy.stats import beta

    a = 1.0 - confidence
    low = 0.0 if k == 0 else float(beta.ppf(a / 2, k, n - k + 1))
    high = 1.0 if k == n else float(beta.ppf(1 - a / 2, k + 1, n - k))
    return low, high


def interval(k, n):
    low, high = clopper_pearson(int(k), int(n))
    return {"estimate": float(k) / n, "low": low, "high": high, "losses": int(k)}


@dataclass(frozen=True)
class Job:
    """Everything a chunk needs (picklable: sent to workers)."""

    plans: tuple
    errors: tuple
    wind_mps: float
    update_s: float
    seed: int


def run_chunk(job, k, n, keep_paths=0):
    """Fly chunk ``k`` (``n`` runs) of ``job``: its separations, peaks, misses, law ends."""
    rng = np.random.default_rng(np.random.SeedSequence([int(job.seed), int(k)]))
    c = fly_runs(job.plans, job.errors, n, rng, wind_mps=job.wind_mps, update_s=job.update_s,
                 keep_paths=keep_paths)
    return {"k": k, "min_sep": c.min_sep, "peak": c.peak, "miss": c.miss,
            "range_end": c.range_end, "comply": c.comply, "paths": c.paths,
            "path_t": c.path_t}


def _init_worker(parent):
    os.environ["OMP_NUM_THREADS"] = "1"
    from designer.sweeps import interrupts

    interrupts.worker_setup(parent)


def chunks_of(runs):
    out, k = [], 0
    while k * CHUNK < runs:
        out.append((k, min(CHUNK, runs - k * CHUNK)))
        k += 1
    return out


class Stop(Exception):
    """Raised by a campaign's ``stop`` test: enough is known (a sequential decision)."""


def fly_campaign(job, runs, *, workers=1, dask_address=None, progress=False, keep_paths=0,
                 stop=None):
    """Every chunk of ``runs`` runs flown; the chunks' answers in chunk order. ``stop``
    (callable on the answers so far) ends the campaign early when it returns True: then the
    answers are those of the chunks flown (the robust design's early rejection)."""
    todo = chunks_of(runs)
    bar = _bar(runs, progress)
    got = {}

    def take(ans):
        got[ans["k"]] = ans
        if bar is not None:
            bar.update(ans["min_sep"].shape[1])
        if stop is not None and stop(got):
            raise Stop

    try:
        if dask_address is not None:
            _run_dask(dask_address, job, todo, take, keep_paths)
        elif workers <= 1 or len(todo) == 1:
            from designer.sweeps import interrupts

            for k, n in todo:
                take(run_chunk(job, k, n, keep_paths if k == 0 else 0))
                interrupts.check()
        else:
            _run_local(workers, job, todo, take, keep_paths)
    except Stop:
        return [got[k] for k in sorted(got)]
    finally:
        if bar is not None:
            bar.close()
    return [got[k] for k, _ in todo]


def _run_local(workers, job, todo, take, keep_paths):
    import multiprocessing as mp
    from concurrent.futures import ProcessPoolExecutor, as_completed

    from designer.sweeps import interrupts

    ctx = mp.get_context("spawn")
    old = os.environ.get("OMP_NUM_THREADS")
    os.environ["OMP_NUM_THREADS"] = "1"
    pool = ProcessPoolExecutor(max_workers=min(workers, len(todo)), mp_context=ctx,
                               initializer=_init_worker, initargs=(os.getpid(),))
    try:
        futs = [pool.submit(run_chunk, job, k, n, keep_paths if k == 0 else 0)
                for k, n in todo]
        for f in as_completed(futs):
            take(f.result())
        pool.shutdown(wait=True)
    except BaseException:
        with interrupts.deferred():
            for p in list(getattr(pool, "_processes", {}).values()):
                p.kill()
            pool.shutdown(wait=False, cancel_futures=True)
        raise
    finally:
        if old is None:
            os.environ.pop("OMP_NUM_THREADS", None)
        else:
            os.environ["OMP_NUM_THREADS"] = old


def _run_dask(address, job, todo, take, keep_paths):
    from designer.inputs.checks import ScenarioError

    try:
        from distributed import Client, as_completed
    except ImportError:
        raise ScenarioError("--dask: needs the optional extra: pip install '.[dask]'") from None
    try:
        client = Client(address, timeout="10s")
    except OSError as exc:
        raise ScenarioError(f"--dask: cannot reach the scheduler at {address} ({exc})") from None
    try:
        futs = [client.submit(run_chunk, job, k, n, keep_paths if k == 0 else 0, pure=False)
                for k, n in todo]
        for f in as_completed(futs):
            take(f.result())
    finally:
        client.close()


def _bar(total, progress):
    if not progress:
        return None
    try:
        from tqdm import tqdm
    except ImportError:
        return None
    return tqdm(total=total, unit="run", file=sys.stderr, desc="dispersion")


def job_of(result, uncertainty, seed):
    plans = tuple(plans_of(result))
    errors = tuple(uncertainty.of(p.name) for p in plans)
    return Job(plans=plans, errors=errors, wind_mps=uncertainty.wind_mps,
               update_s=uncertainty.update_s, seed=seed)


def dispersion(result, uncertainty, *, runs, seed=0, workers=1, dask_address=None,
               progress=False, keep_paths=KEPT_PATHS, scenario_radii=None):
    """Fly the campaign of ``result`` under ``uncertainty`` and summarise it.

    ``scenario_radii`` (name -> radius) judges the separations against the scenario's radii
    rather than the result's (a robust design's result carries the scenario's already).

    Returns (the ``designer.dispersion/1`` dict, the flown paths for the fan figure)."""
    job = job_of(result, uncertainty, seed)
    answers = fly_campaign(job, runs, workers=workers, dask_address=dask_address,
                           progress=progress, keep_paths=keep_paths)
    return summarise(result, uncertainty, job, answers, runs, seed, scenario_radii)


def summarise(result, uncertainty, job, answers, runs, seed, scenario_radii=None):
    plans = job.plans
    names = [p.name for p in plans]
    radii = {p.name: p.radius for p in plans}
    if scenario_radii:
        radii.update(scenario_radii)
    U = len(plans)
    pairs = [(i, j) for i in range(U) for j in range(i + 1, U)]
    sep = np.concatenate([a["min_sep"] for a in answers], axis=1)
    peak = np.concatenate([a["peak"] for a in answers], axis=1)
    miss = np.concatenate([a["miss"] for a in answers], axis=1)
    rng_end = np.concatenate([a["range_end"] for a in answers], axis=1)
    comply = np.concatenate([a["comply"] for a in answers], axis=1)
    req = np.array([radii[names[i]] + radii[names[j]] for i, j in pairs])
    ratio = sep / req[:, None]
    lost = ratio < 1.0
    any_lost = np.any(lost, axis=0)
    nominal_sep, nominal_peaks = nominal_of(result)
    pair_out = []
    for q, (i, j) in enumerate(pairs):
        r = ratio[q]
        key = (names[i], names[j])
        nom = nominal_sep.get(key)
        pair_out.append({
            "uavs": [names[i], names[j]],
            "required_separation_m": float(req[q]),
            "loss_probability": interval(int(lost[q].sum()), runs),
            "separation_ratio_quantiles": {k: float(np.quantile(r, float(k))) for k in QUANTILES},
            "worst_separation_ratio": float(r.min()),
            "worst_run": int(np.argmin(r)),
            "nominal_separation_ratio": None if nom is None else float(nom / req[q]),
        })
    peaks, misses, ends = {}, {}, {}
    for u, p in enumerate(plans):
        row = peak[u]
        peaks[p.name] = {**{k: float(np.quantile(row, float(k))) for k in PEAK_QUANTILES},
                         "max": float(row.max()), "limit": p.max_overload_g,
                         "over_limit": float(np.mean(row > p.max_overload_g * (1.0 + 1e-9))),
                         "nominal": float(max(nominal_peaks[p.name]))}
        if p.target is not None:
            m = miss[u]
            misses[p.name] = {**{k: float(np.quantile(m, float(k))) for k in PEAK_QUANTILES},
                              "max": float(m.max())}
        if p.law1 is not None:
            ends[p.name] = float(np.mean(rng_end[u]))
    out = {
        "schema": SCHEMA,
        "name": getattr(result, "name", "scenario"),
        "runs": int(runs),
        "seed": int(seed),
        "uncertainty": uncertainty.as_dict(),
        "law_end": "range",
        "loss_probability": interval(int(any_lost.sum()), runs),
        "pairs": pair_out,
        "peak_overload_g": peaks,
        "arrival_miss_m": misses,
        "law_ended_on_range_before_t_reach": ends,
        "noncompliant_runs": {p.name: int((~comply[u]).sum()) for u, p in enumerate(plans)
                              if p.law1 is not None},
        "worst_separation_ratio": float(ratio.min()),
        "margin_curve": margin_curve(ratio),
    }
    paths = answers[0].get("paths")
    fan = None if paths is None else {"t": answers[0]["path_t"], "x": paths, "names": names,
                                      "ratio": ratio[:, :paths.shape[-1]].min(axis=0)}
    return out, fan, ratio


def alone(result, *, update_s=0.05):
    """Non-compliance without errors: for every UAV j flying straight (run j), the separation
    of each pair (i, j) that UAV i achieves alone with its gains, as a ratio of the required
    separation. A list of {"uav", "partner_straight", "separation_ratio"}."""
    from designer.inputs.uncertainty import Errors

    plans = plans_of(result)
    U = len(plans)
    comply = ~np.eye(U, dtype=bool)  # run j: UAV j flies straight
    c = fly_runs(plans, [Errors()] * U, U, np.random.default_rng(0), update_s=update_s,
                 comply=comply)
    pairs = [(i, j) for i in range(U) for j in range(i + 1, U)]
    out = []
    for q, (i, j) in enumerate(pairs):
        req = plans[i].radius + plans[j].radius
        for me, other in ((i, j), (j, i)):
            if plans[me].law1 is None:
                continue
            out.append({"uav": plans[me].name, "partner_straight": plans[other].name,
                        "separation_ratio": float(c.min_sep[q, other] / req)})
    return out


#: Margins of the estimated curve of the loss against the aim margin.
CURVE_MARGINS = (0.0, 0.005, 0.01, 0.02, 0.03, 0.05, 0.1)


def margin_curve(ratio):
    """An estimate, from these runs, of the loss a design with aim margin m would show: the
    fraction of runs whose least ratio times (1 + m) is below 1 (the flown errors scaled
    with the aim; a robust design flies each margin instead)."""
    worst = ratio.min(axis=0)
    n = worst.size
    return [{"margin": m, **interval(int(np.sum(worst * (1 + m) < 1.0)), n)}
            for m in CURVE_MARGINS]
