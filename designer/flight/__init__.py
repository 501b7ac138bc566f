"""Every flown simulation: the validation of a pair (docs/law.md), flown
histories for the figures, and phase 2 back to the target (section 3b). No solver here."""

from designer.flight.kinematics import FlownUav
from designer.flight.phase2 import Phase2Flight, fly_phase2
from designer.flight.tracks import Track, fly_phase1
from designer.flight.validate import BAND, Validation, fly

__all__ = ["BAND", "FlownUav", "Phase2Flight", "Track", "Validation", "fly", "fly_phase1",
           "fly_phase2"]
