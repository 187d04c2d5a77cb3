"""The ``sgim`` command line (:mod:`sgim.cli.app` holds the application and its error handling): run and resume experiments, sweeps (local or on a Dask cluster), results and
reports; list environments, algorithms and parameters.

One place (:class:`_Commands`) turns the library's expected errors (configuration, run folder, damaged
file, output location, cluster: ``_expected()``) and every usage error into one line on stderr naming the
problem and exit code 2; an unexpected error keeps its traceback (it is a bug).  SIGINT and SIGTERM end a
command with exit code 130; a run stops at its next episode, its last checkpoint intact.
"""

from __future__ import annotations

import os
import sys

from . import experiments, listings, render  # noqa: F401  (each registers its commands on the app)
from .app import INTERRUPTS, app, die

__all__ = ["INTERRUPTS", "app", "die", "main"]


def main() -> None:
    if os.getcwd() not in sys.path:   # --env module:Class finds a module in the current folder, as `python -m` does
        sys.path.append(os.getcwd())
    app()


if __name__ == "__main__":
    main()
