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


#: The keys of a chunk's answer (:func:`run_chunk`).
ANSWER_KEYS = ("k", "min_sep", "peak", "miss", "range_end", "comply", "paths", "path_t")


def journal_folder(out):
    """Where the chunks of a campaign written to ``out`` are kept until it is whole."""
    return f"{out}.partial"


class ChunkJournal:
    """The chunks of a campaign flown so far: one ``chunk-K.npz`` a chunk in ``folder``,
    each written atomically as it is taken, under a key of everything that decides the
    chunks (the job, the runs, the paths kept, the chunk size and the designer's source).
    A campaign stopped by Ctrl-C or a crash and run again flies only the chunks missing, and
    writes the same file as if never stopped; a journal of another campaign is replaced.
    :func:`clear_journal` removes it once the file is written."""

    def __init__(self, folder, job, runs, keep_paths):
        import hashlib
        import pickle

        from designer.calls import source_digest

        self.folder = folder
        blob = pickle.dumps((job, int(runs), int(keep_paths), CHUNK, SCHEMA, source_digest()))
        self.key = hashlib.sha256(blob).hexdigest()

    def _key_file(self):
        return os.path.join(self.folder, "campaign.key")

    def done(self):
        """The answers of the chunks already flown (by chunk), or {} for a fresh start."""
        try:
            with open(self._key_file(), encoding="utf-8") as fh:
                same = fh.read().strip() == self.key
        except OSError:
            same = False
        if not same:
            self.clear()
            os.makedirs(self.folder, exist_ok=True)
            from designer.files import write_atomic

            write_atomic(self._key_file(), self.key + "\n")
            return {}
        out = {}
        for name in sorted(os.listdir(self.folder)):
            if name.startswith("chunk-") and name.endswith(".npz"):
                with np.load(os.path.join(self.folder, name), allow_pickle=False) as z:
                    ans = {k: z[k] for k in z.files}
                ans["k"] = int(ans["k"])
                for key in ANSWER_KEYS:  # an answer's None is not stored
                    ans.setdefault(key, None)
                out[ans["k"]] = ans
        return out

    def add(self, ans):
        """Keep chunk ``ans`` (its arrays; a missing one is None)."""
        arrays = {k: np.asarray(v) for k, v in ans.items() if v is not None}
        tmp = os.path.join(self.folder, f".chunk-{ans['k']}.tmp.npz")
        np.savez(tmp, **arrays)
        os.replace(tmp, os.path.join(self.folder, f"chunk-{ans['k']}.npz"))

    def clear(self):
        clear_journal(self.folder)


def clear_journal(folder):
    """Remove a campaign's journal folder (its file is whole, or the journal is another's)."""
    import shutil

    shutil.rmtree(folder, ignore_errors=True)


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
    from designer.sweeps.heap import roomy_heap

    rng = np.random.default_rng(np.random.SeedSequence([int(job.seed), int(k)]))
    with roomy_heap():  # its blocks' arrays reuse the heap, not fresh pages (docs/speed.md)
        c = fly_runs(job.plans, job.errors, n, rng, wind_mps=job.wind_mps,
                     update_s=job.update_s, keep_paths=keep_paths)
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
                 stop=None, sink=None, journal=None):
    """Every chunk of ``runs`` runs flown; the chunks' answers in chunk order. ``stop``
    (callable on the answers so far) ends the campaign early when it returns True: then the
    answers are those of the chunks flown (the robust design's early rejection). With
    ``sink`` (callable), each answer is handed to it as it comes (in any order) and not
    kept: a campaign of any size then holds one chunk's answers at a time (and returns []).
    With ``journal`` (a :class:`ChunkJournal`) the chunks it holds are taken from it and only
    the others flown, each kept in it as it comes."""
    todo = chunks_of(runs)
    bar = _bar(runs, progress)
    got = {}
    before = journal.done() if journal is not None else {}
    todo = [(k, n) for k, n in todo if k not in before]

    def take(ans, kept=False):
        if journal is not None and not kept:
            journal.add(ans)
        if sink is not None:
            sink(ans)
        else:
            got[ans["k"]] = ans
        if bar is not None:
            bar.update(ans["min_sep"].shape[1])
        if stop is not None and stop(got):
            raise Stop

    try:
        for k in sorted(before):
            take(before.pop(k), kept=True)
        if not todo:  # the journal held every chunk
            return [got[k] for k in sorted(got)] if sink is None else []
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
    return [got[k] for k in sorted(got)] if sink is None else []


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
        futs = {pool.submit(run_chunk, job, k, n, keep_paths if k == 0 else 0)
                for k, n in todo}
        for f in as_completed(futs):
            futs.discard(f)  # its answer is not held once taken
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
        done = as_completed([client.submit(run_chunk, job, k, n, keep_paths if k == 0 else 0,
                                           pure=False) for k, n in todo])
        for f in done:  # each answer released on the cluster once taken
            ans = f.result()
            f.release()
            take(ans)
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
               progress=False, keep_paths=KEPT_PATHS, scenario_radii=None, journal=None):
    """Fly the campaign of ``result`` under ``uncertainty`` and summarise it.

    ``scenario_radii`` (name -> radius) judges the separations against the scenario's radii
    rather than the result's (a robust design's result carries the scenario's already).
    ``journal`` (a folder, :func:`journal_folder`) keeps the chunks as they are flown, and a
    campaign run again takes the ones it holds (:class:`ChunkJournal`).

    Returns (the ``designer.dispersion/1`` dict, the flown paths for the fan figure)."""
    job = job_of(result, uncertainty, seed)
    tally = Tally(job, runs, scenario_radii)
    kept = None if journal is None else ChunkJournal(journal, job, runs, keep_paths)
    fly_campaign(job, runs, workers=workers, dask_address=dask_address, progress=progress,
                 keep_paths=keep_paths, sink=tally.add, journal=kept)
    return tally.summary(result, uncertainty, seed)


def summarise(result, uncertainty, job, answers, runs, seed, scenario_radii=None):
    """The summary of the chunks' ``answers`` (a list, as :func:`fly_campaign` gives them)."""
    runs = sum(a["min_sep"].shape[1] for a in answers) if answers else runs
    tally = Tally(job, runs, scenario_radii)
    for a in answers:
        tally.add(a, offset=sum(b["min_sep"].shape[1] for b in answers if b["k"] < a["k"]))
    return tally.summary(result, uncertainty, seed)


def summary_bytes(n_uavs, runs):
    """The most memory a campaign's summary (:class:`Tally`) takes for ``runs`` runs of
    ``n_uavs`` UAVs: 8 bytes per run for each pair's separation ratio, each UAV's peak and
    each UAV's arrival miss."""
    return 8 * int(runs) * (n_uavs * (n_uavs - 1) // 2 + 2 * n_uavs)


def available_memory():
    """The memory the system says is available (bytes: /proc/meminfo's MemAvailable), or
    None where it does not say."""
    try:
        with open("/proc/meminfo", encoding="ascii") as fh:
            for line in fh:
                if line.startswith("MemAvailable:"):
                    return int(line.split()[1]) * 1024
    except (OSError, ValueError, IndexError):
        return None
    return None


class Tally:
    """A campaign's statistics gathered chunk by chunk, in any order: per run it keeps what
    the quantiles need -- each pair's separation ratio, each UAV's peak overload and its
    arrival miss (8 bytes each) -- and counts the rest (law ends, non-compliance); the paths
    of chunk 0 for the fan. Chunk k's runs take the places k * CHUNK on, so that the summary
    is the same whatever order the chunks come in."""

    def __init__(self, job, runs, scenario_radii=None):
        plans = job.plans
        self.job, self.runs = job, int(runs)
        self.names = [p.name for p in plans]
        radii = {p.name: p.radius for p in plans}
        if scenario_radii:
            radii.update(scenario_radii)
        U = len(plans)
        self.pairs = [(i, j) for i in range(U) for j in range(i + 1, U)]
        self.req = np.array([radii[self.names[i]] + radii[self.names[j]]
                             for i, j in self.pairs])
        self.ratio = np.full((len(self.pairs), self.runs), np.nan)
        self.peak = np.full((U, self.runs), np.nan)
        self.targets = [u for u, p in enumerate(plans) if p.target is not None]
        self.miss = np.full((len(self.targets), self.runs), np.nan)
        self.range_end = np.zeros(U, dtype=np.int64)
        self.noncompliant = np.zeros(U, dtype=np.int64)
        self.flown = 0
        self.fan = None

    def add(self, ans, offset=None):
        n = ans["min_sep"].shape[1]
        at = ans["k"] * CHUNK if offset is None else offset
        sl = slice(at, at + n)
        self.ratio[:, sl] = ans["min_sep"] / self.req[:, None]
        self.peak[:, sl] = ans["peak"]
        self.miss[:, sl] = ans["miss"][self.targets]
        self.range_end += np.sum(ans["range_end"], axis=1)
        self.noncompliant += np.sum(~ans["comply"], axis=1)
        self.flown += n
        if ans["k"] == 0 and ans.get("paths") is not None:
            self.fan = (ans["path_t"], ans["paths"])

    def summary(self, result, uncertainty, seed):
        """(the ``designer.dispersion/1`` dict, the fan's paths or None, the ratios (P, runs))."""
        plans, names, runs = self.job.plans, self.names, self.runs
        if self.flown != runs:
            raise RuntimeError(f"{self.flown} of {runs} runs were flown")
        ratio = self.ratio
        lost = ratio < 1.0
        any_lost = np.any(lost, axis=0)
        nominal_sep, nominal_peaks = nominal_of(result)
        pair_out = []
        for q, (i, j) in enumerate(self.pairs):
            r = ratio[q]
            nom = nominal_sep.get((names[i], names[j]))
            pair_out.append({
                "uavs": [names[i], names[j]],
                "required_separation_m": float(self.req[q]),
                "loss_probability": interval(int(lost[q].sum()), runs),
                "separation_ratio_quantiles": {k: float(np.quantile(r, float(k)))
                                               for k in QUANTILES},
                "worst_separation_ratio": float(r.min()),
                "worst_run": int(np.argmin(r)),
                "nominal_separation_ratio": None if nom is None else float(nom / self.req[q]),
            })
        peaks, misses, ends = {}, {}, {}
        for u, p in enumerate(plans):
            row = self.peak[u]
            peaks[p.name] = {**{k: float(np.quantile(row, float(k))) for k in PEAK_QUANTILES},
                             "max": float(row.max()), "limit": p.max_overload_g,
                             "over_limit": float(np.mean(row > p.max_overload_g
                                                         * (1.0 + 1e-9))),
                             "nominal": float(max(nominal_peaks[p.name]))}
            if p.target is not None:
                m = self.miss[self.targets.index(u)]
                misses[p.name] = {**{k: float(np.quantile(m, float(k)))
                                     for k in PEAK_QUANTILES}, "max": float(m.max())}
            if p.law1 is not None:
                ends[p.name] = float(self.range_end[u] / runs)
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
            "noncompliant_runs": {p.name: int(self.noncompliant[u])
                                  for u, p in enumerate(plans) if p.law1 is not None},
            "worst_separation_ratio": float(ratio.min()),
            "margin_curve": margin_curve(ratio),
        }
        fan = None
        if self.fan is not None:
            t, paths = self.fan
            fan = {"t": t, "x": paths, "names": names,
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
