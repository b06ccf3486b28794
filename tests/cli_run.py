"""Running ``drake-imit`` in-process, as the end-to-end tests do."""

from __future__ import annotations

from drake_imit.cli import main


def run_cli(*args: str) -> int:
    """The exit status of ``drake-imit ARGS`` (argument errors exit through SystemExit)."""
    try:
        return main(list(args))
    except SystemExit as exit_:
        return int(exit_.code)
