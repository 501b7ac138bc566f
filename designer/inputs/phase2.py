"""The ``[phase2]`` table of a scenario: how a pair's return to its targets is switched
(docs/scenario.md, docs/law.md section 6).

    [phase2]
    switch = "designer"     # "designer" (default) | "paper"
    switch_time_s = 31.34   # optional: the switch time from t0 (s), both UAVs

``"designer"`` designs each UAV's phase-2 gains by the NLP from the state it has at the
switch (eq. (5) at the switch, eq. (6) at arrival, within its overload limit).
``"paper"`` is the paper's construction of Fig. 10: ``c = (1 - N)*theta_P`` with theta_P the
bearing to the target from the nominal conflict point (where the unmanoeuvred UAVs would
meet), ``b0`` from eq. (5) so that the heading is continuous at the switch, N and b1 those of
the UAV's phase 1 (:func:`models.law.paper_return_gains`). ``switch_time_s`` fixes the switch
(default: the designer's, after each UAV's t_reach and the pair's closest approach); a fixed
switch is not moved later when phase 2 brings the pair together again.

Both are for a planar pair with targets; elsewhere the table is refused.
"""

from dataclasses import dataclass

from designer.inputs.checks import ScenarioError, no_unknown, number, string

#: The phase-2 constructions.
SWITCHES = ("designer", "paper")
KEYS = {"switch", "switch_time_s"}


@dataclass(frozen=True)
class Phase2Settings:
    """How phase 2 is switched and designed (module docstring)."""

    switch: str = "designer"
    switch_time_s: float | None = None
    #: Whether the scenario gave a ``[phase2]`` table.
    declared: bool = False

    @property
    def fixed(self):
        """The switch time is the user's (not moved by the whole-flight check)."""
        return self.switch_time_s is not None


def split(data):
    """Take ``[phase2]`` out of a parsed scenario document: (the document without it, its
    :class:`Phase2Settings`). The hook of :meth:`designer.inputs.scenario.Scenario.from_dict`."""
    if not isinstance(data, dict) or "phase2" not in data:
        return data, Phase2Settings()
    data = dict(data)
    d = data.pop("phase2")
    if not isinstance(d, dict):
        raise ScenarioError("phase2: must be a table [phase2]")
    no_unknown(d, KEYS, "phase2.")
    out = Phase2Settings(
        switch=string(d, "switch", "phase2.", default="designer", choices=SWITCHES),
        switch_time_s=number(d, "switch_time_s", "phase2.", lo=0.0, lo_open=True),
        declared=True)
    return data, out


def check(settings, uavs, *, fleet, dimension):
    """Refuse a ``[phase2]`` table the scenario cannot use (raises ScenarioError)."""
    if not settings.declared:
        return
    if fleet or dimension != 2:
        what = "a fleet" if fleet else "a 3D pair"
        raise ScenarioError(f"phase2: the [phase2] table is for a planar pair (the paper's "
                            f"section 4); this scenario is {what}, whose switches are the "
                            "designer's")
    if not any(u.target_m is not None for u in uavs):
        raise ScenarioError("phase2: no [[uav]] has a target_m; [phase2] sets how the UAVs "
                            "switch back to their targets")
