"""The gain design of a pair: each UAV's gains, the re-aiming on the flown pass, phase 2, and the
typed result (its JSON follows from its declaration, :mod:`designer.gains.codec`)."""

from designer.gains.mission import fly_mission
from designer.gains.pair import design
from designer.gains.result import DesignResult, Kind, Status, WarmStart

__all__ = ["DesignResult", "Kind", "Status", "WarmStart", "design", "fly_mission"]
