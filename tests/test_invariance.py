"""Invariances: rotating, translating or consistently scaling the whole encounter changes no
gain except as the law implies (STYLE.md, tests, kind 3).

Rotation by a about any point, plus a translation: every direction moves by a (positions,
headings, so psi0 and theta0 mod 2*pi), no time or length changes. The law
psi = N*theta + c + b0*exp(-b1*t) then needs, with theta' = theta + (theta0' - theta0) and
psi' = psi + a (mod 2*pi):

    c' = c - (N - 1)*(theta0' - theta0)      (mod 2*pi)

For integer N (the paper's N = 4) this is c' = c + (1 - N)*a mod 2*pi whatever branch theta0'
lands on; for non-integer N a 2*pi jump of theta0's branch (section 2: theta0 within pi of
psi0 in [0, 2*pi)) shifts c by (N - 1)*2*pi, so the first form is the one to check.

Scaling lengths (positions, radii) and speeds by k keeps every time and angle, so N, b0, b1,
c, t_reach and theta0 are unchanged; the separation scales by k and the overload
V*|dpsi/dt|/g0 by k (so the limits are scaled by k too, to keep the same constraint).

Tolerances: the designs differ only by rounding and by the validator's integration
(rtol 1e-10) feeding the re-aiming secant; measured differences are ~1e-8 in the gains and
~1e-5 m in the separation, ~6e-5 relative in the sampled peaks. The checks use 1e-6 for gains
and times, 0.5 m for separations and 1e-3 relative for peaks: loose for the numerics, tight
against any real dependence on the frame (which moves these by orders of magnitude more).
"""

import copy
import math

import pytest
from conftest import design_data, load_example

PIVOT = (12345.0, -6789.0)
SHIFT = (-40000.0, 25000.0)
GAIN_TOL = 1e-6
SEP_TOL_M = 0.5
PEAK_REL = 1e-3


def _mod2pi(x):
    return math.remainder(x, 2.0 * math.pi)


def rotated(data, angle, pivot=PIVOT, shift=SHIFT):
    """The scenario dict rotated by ``angle`` about ``pivot``, then shifted by ``shift``."""
    d = copy.deepcopy(data)
    ca, sa = math.cos(angle), math.sin(angle)

    def move(p):
        x, y = p[0] - pivot[0], p[1] - pivot[1]
        return [pivot[0] + ca * x - sa * y + shift[0], pivot[1] + sa * x + ca * y + shift[1]]

    for u in d["uav"]:
        u["position_m"] = move(u["position_m"])
        # within one turn: the loader refuses radians beyond 2*pi (likely degrees)
        u["heading_rad"] = math.remainder(u["heading_rad"] + angle, 2 * math.pi)
        if "target_m" in u:
            u["target_m"] = move(u["target_m"])
    return d


def scaled(data, k):
    """Lengths and speeds times k; overload limits times k (overload scales with k)."""
    d = copy.deepcopy(data)
    for u in d["uav"]:
        u["position_m"] = [k * x for x in u["position_m"]]
        u["speed_mps"] *= k
        u["radius_m"] *= k
        u["max_overload_g"] *= k
        if "target_m" in u:
            u["target_m"] = [k * x for x in u["target_m"]]
    if "aim_distance_m" in d.get("design", {}):
        d["design"]["aim_distance_m"] *= k
    return d


def _rotate_vec(v, angle):
    return [math.cos(angle) * v[0] - math.sin(angle) * v[1],
            math.sin(angle) * v[0] + math.cos(angle) * v[1]]


CASES = ["paper_table1", "paper_free_gains"]
# 0.7 and 2.5 keep psi0's branch for A; -2.0 and 4.0 push B's psi0 (pi) across 2*pi, so
# theta0's branch jumps by 2*pi there.
ANGLES = [0.7, 2.5, -2.0, 4.0]


@pytest.mark.parametrize("angle", ANGLES)
@pytest.mark.parametrize("name", CASES)
def test_rotation_and_translation(example_design, name, angle):
    base = example_design(name).to_dict()
    res = design_data(rotated(load_example(name), angle))
    new = res.to_dict()
    assert res.success, new["message"]
    assert new["allocation"]["side"] == base["allocation"]["side"]
    v0, v1 = base["validation"], new["validation"]
    assert v1["min_separation_m"] == pytest.approx(v0["min_separation_m"], abs=SEP_TOL_M)
    assert v1["peak_overload_g"] == pytest.approx(v0["peak_overload_g"], rel=PEAK_REL)
    for u0, u1 in zip(base["uavs"], new["uavs"], strict=True):
        g0, g1 = u0["gains"], u1["gains"]
        n_gain = g1["N"]
        assert n_gain == pytest.approx(g0["N"], abs=GAIN_TOL)
        assert g1["b1"] == pytest.approx(g0["b1"], abs=GAIN_TOL)
        assert g1["b0"] == pytest.approx(g0["b0"], abs=GAIN_TOL)
        assert u1["t_reach_s"] == pytest.approx(u0["t_reach_s"], abs=GAIN_TOL * u0["t_reach_s"])
        # directions move by the rotation, modulo 2*pi (branch choices of section 2)
        dtheta = u1["theta0_rad"] - u0["theta0_rad"]
        assert _mod2pi(dtheta - angle) == pytest.approx(0.0, abs=GAIN_TOL)
        assert _mod2pi(u1["psi0_rad"] - u0["psi0_rad"] - angle) == pytest.approx(0.0,
                                                                                abs=GAIN_TOL)
        assert 0.0 <= u1["psi0_rad"] < 2 * math.pi
        assert abs(u1["theta0_rad"] - u1["psi0_rad"]) <= math.pi
        # c as the law implies (module docstring)
        assert _mod2pi(g1["c"] - g0["c"] + (n_gain - 1.0) * dtheta) == pytest.approx(
            0.0, abs=10 * GAIN_TOL)
        if float(n_gain).is_integer():
            assert _mod2pi(g1["c"] - g0["c"] - (1.0 - n_gain) * angle) == pytest.approx(
                0.0, abs=10 * GAIN_TOL)
        # and the law's heading at t0 is the rotated psi0 (eq. (5)): cos/sin equality
        psi_start = n_gain * u1["theta0_rad"] + g1["c"] + g1["b0"]
        assert math.cos(psi_start) == pytest.approx(math.cos(u0["psi0_rad"] + angle), abs=1e-6)
        assert math.sin(psi_start) == pytest.approx(math.sin(u0["psi0_rad"] + angle), abs=1e-6)
        # the frame velocity is the partner's velocity, rotated
        assert u1["frame_velocity_mps"] == pytest.approx(
            _rotate_vec(u0["frame_velocity_mps"], angle), abs=1e-6)


@pytest.mark.parametrize("k", [0.5, 3.0])
@pytest.mark.parametrize("name", CASES)
def test_consistent_scaling(example_design, name, k):
    base = example_design(name).to_dict()
    res = design_data(scaled(load_example(name), k))
    new = res.to_dict()
    assert res.success, new["message"]
    v0, v1 = base["validation"], new["validation"]
    assert v1["min_separation_m"] == pytest.approx(k * v0["min_separation_m"], abs=k * SEP_TOL_M)
    assert v1["tangency_error"] == pytest.approx(v0["tangency_error"], abs=SEP_TOL_M / 3000.0)
    assert v1["peak_overload_g"] == pytest.approx([k * p for p in v0["peak_overload_g"]],
                                                  rel=PEAK_REL)
    for u0, u1 in zip(base["uavs"], new["uavs"], strict=True):
        for key in ("N", "b0", "b1", "c"):
            assert u1["gains"][key] == pytest.approx(u0["gains"][key], abs=GAIN_TOL), key
        assert u1["t_reach_s"] == pytest.approx(u0["t_reach_s"], rel=GAIN_TOL)
        assert u1["theta0_rad"] == pytest.approx(u0["theta0_rad"], abs=GAIN_TOL)
        assert u1["psi0_rad"] == pytest.approx(u0["psi0_rad"], abs=GAIN_TOL)
        assert u1["aim_distance_m"] == pytest.approx(k * u0["aim_distance_m"], rel=GAIN_TOL)


def mirrored(data):
    """The scenario reflected about the x axis (y -> -y, heading -> -heading), side swapped."""
    d = copy.deepcopy(data)
    for u in d["uav"]:
        u["position_m"] = [u["position_m"][0], -u["position_m"][1]]
        u["heading_rad"] = -u["heading_rad"]
        if "target_m" in u:
            u["target_m"] = [u["target_m"][0], -u["target_m"][1]]
    d.setdefault("allocation", {})["side"] = "right"
    return d


@pytest.mark.parametrize("name", CASES)
def test_mirror_image(example_design, name):
    """A reflection turns every angle to its negative and left into right.

    With theta' = -theta and psi' = -psi (mod 2*pi) the law needs b0' = -b0 and
    c' = -c - (N - 1)*(theta0' + theta0) (mod 2*pi); N, b1, t_reach, the pass and the
    overloads are unchanged. Tolerances as for the rotation.
    """
    base = example_design(name).to_dict()
    assert base["allocation"]["side"] == "left"  # the head-on tie of the examples
    new = design_data(mirrored(load_example(name))).to_dict()
    assert new["success"], new["message"]
    assert new["allocation"]["side"] == "right"
    v0, v1 = base["validation"], new["validation"]
    assert v1["min_separation_m"] == pytest.approx(v0["min_separation_m"], abs=SEP_TOL_M)
    assert v1["peak_overload_g"] == pytest.approx(v0["peak_overload_g"], rel=PEAK_REL)
    for u0, u1 in zip(base["uavs"], new["uavs"], strict=True):
        g0, g1 = u0["gains"], u1["gains"]
        assert g1["N"] == pytest.approx(g0["N"], abs=GAIN_TOL)
        assert g1["b1"] == pytest.approx(g0["b1"], abs=GAIN_TOL)
        assert g1["b0"] == pytest.approx(-g0["b0"], abs=GAIN_TOL)
        assert u1["t_reach_s"] == pytest.approx(u0["t_reach_s"], rel=GAIN_TOL)
        theta_sum = u1["theta0_rad"] + u0["theta0_rad"]
        assert _mod2pi(theta_sum) == pytest.approx(0.0, abs=GAIN_TOL)
        assert _mod2pi(g1["c"] + g0["c"] + (g1["N"] - 1.0) * theta_sum) == pytest.approx(
            0.0, abs=10 * GAIN_TOL)


def test_same_input_same_output(program):
    """Designing the same scenario twice gives the same numbers (no hidden solver state)."""
    first = design_data(load_example("paper_free_gains"), program=program).to_dict()
    second = design_data(load_example("paper_free_gains"), program=program).to_dict()
    for u0, u1 in zip(first["uavs"], second["uavs"], strict=True):
        # bit-for-bit up to a last-digit difference (1e-12) from any reordering of sums
        assert u1["gains"] == pytest.approx(u0["gains"], rel=1e-12, abs=1e-12)
        assert u1["t_reach_s"] == pytest.approx(u0["t_reach_s"], rel=1e-12)
    assert second["validation"]["min_separation_m"] == pytest.approx(
        first["validation"]["min_separation_m"], rel=1e-12)
