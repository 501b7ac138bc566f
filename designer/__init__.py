"""Offset-guidance gain designer: CasADi/IPOPT design, validation and export of the gains."""

__version__ = "0.1.0"

__all__ = ["__version__"]
