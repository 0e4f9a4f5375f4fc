"""The ``singval`` command line: ``singval validate CONFIG``, ``singval run CONFIG``.

Commands live in :mod:`singval.cli.commands`; :func:`main` is the console-script entry point.
Exit codes: 0 certified / OK, 3 a bound is violated, 1 infeasible or solver failure, 2 bad input.
"""

from singval.cli.commands import app, main

__all__ = ["app", "main"]
