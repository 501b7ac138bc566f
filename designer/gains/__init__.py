"""The gain design of a pair: each UAV's gains, the re-aiming on the flown pass, phase 2, and the
typed result (its JSON lives in :mod:`designer.gains.result` alone)."""

from designer.gains.mission import fly_mission
from designer.gains.pair import design
from designer.gains.result import DesignResult, Status, WarmStart

__all__ = ["DesignResult", "Status", "WarmStart", "design", "fly_mission"]
