"""Studies the notebooks call: plain data (dicts, arrays, dataclasses), no drawing.

Submodules: ``beyond``, ``convergence``, ``flaplag``, ``stability``, ``stability_map``;
each is imported on first use (``rt.studies.convergence``) or explicitly.
"""

_SUBMODULES = ("beyond", "convergence", "flaplag", "stability", "stability_map")


def __getattr__(name):
    if name in _SUBMODULES:
        import importlib

        return importlib.import_module(f".{name}", __name__)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def __dir__():
    return sorted(list(globals()) + list(_SUBMODULES))
