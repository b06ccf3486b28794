"""drake-imit: goal-directed imitation (Calinon, Guenter, Billard, ICRA 2005) on Drake.

The pipeline stages are modules of this package, called in order by
:mod:`drake_imit.experiment`; see ``docs/internals.md``. For a notebook::

    import drake_imit as di
    r = di.run("bekkering", overrides={"solver.knots": 50})

(:mod:`drake_imit.api`, ``docs/api.md``). Importing the package loads neither Drake nor
matplotlib: its API is loaded on first use.
"""

from typing import Any

__version__ = "0.1.0"

_API = ("run", "Run", "Picture", "scenario_with")
"""Names of :mod:`drake_imit.api` reachable from the package."""

__all__ = ["__version__", *_API]


def __getattr__(name: str) -> Any:
    if name in _API:
        from drake_imit import api

        return getattr(api, name)
    raise AttributeError(f"module 'drake_imit' has no attribute {name!r}")


def __dir__() -> list[str]:
    return sorted([*globals(), *_API])
