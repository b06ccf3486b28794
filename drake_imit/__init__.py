"""drake-imit: goal-directed imitation (Calinon, Guenter, Billard, ICRA 2005) on Drake.

The pipeline stages are modules of this package, called in order by
:mod:`drake_imit.experiment`; see ``docs/internals.md``.
"""

__version__ = "0.1.0"
