"""Names of a package loaded on first use (PEP 562): what the command line imports stays
light (no NumPy, no CasADi) until a command needs more."""

import importlib


def names(package, public):
    """``(__getattr__, __dir__)`` for ``package`` (its ``__name__``), whose public names
    ``public`` maps to the modules defining them; a name is imported once, then cached in
    the package's namespace."""
    space = importlib.import_module(package).__dict__

    def __getattr__(name):
        if name in public:
            value = getattr(importlib.import_module(public[name]), name)
            space[name] = value
            return value
        raise AttributeError(f"module {package!r} has no attribute {name!r}")

    def __dir__():
        return sorted(space.get("__all__", public))

    return __getattr__, __dir__
