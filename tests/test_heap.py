"""The roomy C heap of a chunk of Monte Carlo runs (designer.sweeps.heap): raised for the
chunk, the process's own thresholds put back after it, and the numbers flown unchanged."""

import numpy as np
from example_results import design_json

from designer.sweeps import heap


class FakeLibc:
    def __init__(self):
        self.calls = []

    def mallopt(self, param, value):
        self.calls.append(("mallopt", param, value))
        return 1

    def malloc_trim(self, pad):
        self.calls.append(("malloc_trim", pad))
        return 1


def test_thresholds_raised_then_the_environments_put_back(monkeypatch):
    fake = FakeLibc()
    monkeypatch.setattr(heap, "_LIBC", [fake])
    monkeypatch.setenv("MALLOC_TRIM_THRESHOLD_", "65536")  # a Dask nanny's
    monkeypatch.delenv("MALLOC_MMAP_THRESHOLD_", raising=False)
    with heap.roomy_heap():
        assert fake.calls == [("mallopt", heap.M_MMAP_THRESHOLD, 64 << 20),
                              ("mallopt", heap.M_TRIM_THRESHOLD, 256 << 20)]
    assert fake.calls[2:] == [("mallopt", heap.M_MMAP_THRESHOLD, 128 << 10),
                              ("mallopt", heap.M_TRIM_THRESHOLD, 65536),
                              ("malloc_trim", 0)]


def test_put_back_after_an_error_too(monkeypatch):
    fake = FakeLibc()
    monkeypatch.setattr(heap, "_LIBC", [fake])
    monkeypatch.delenv("MALLOC_TRIM_THRESHOLD_", raising=False)
    try:
        with heap.roomy_heap():
            raise KeyboardInterrupt
    except KeyboardInterrupt:
        pass
    assert fake.calls[-1] == ("malloc_trim", 0)
    assert ("mallopt", heap.M_TRIM_THRESHOLD, 128 << 10) in fake.calls


def test_nothing_done_without_glibc(monkeypatch):
    monkeypatch.setattr(heap, "_LIBC", [None])
    with heap.roomy_heap():
        pass


def test_a_chunk_flies_the_same_numbers_in_the_roomy_heap():
    from designer.flight.dispersion import fly_runs
    from designer.gains.loading import result_of
    from designer.inputs.uncertainty import Errors, Uncertainty
    from designer.sweeps.dispersion.campaign import job_of, run_chunk

    result = result_of(design_json("paper_table1"))
    unc = Uncertainty(default=Errors(position_sigma_m=20.0, speed_error=0.02, lag_s=0.3),
                      update_s=0.05)
    job = job_of(result, unc, 3)
    got = run_chunk(job, 1, 4)
    rng = np.random.default_rng(np.random.SeedSequence([3, 1]))
    ref = fly_runs(job.plans, job.errors, 4, rng, wind_mps=job.wind_mps,
                   update_s=job.update_s)
    assert np.array_equal(got["min_sep"], ref.min_sep)
    assert np.array_equal(got["peak"], ref.peak)
