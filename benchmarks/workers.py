"""What the benchmarks that run each case in a fresh worker process share: the command line (``--out`` under
``results/`` and the hidden ``--worker`` by which the parent starts ``python THIS_FILE --worker ...``), and
reading the worker's answer (the JSON of its last line of output)."""

from __future__ import annotations

import argparse
import json
from pathlib import Path
from typing import Any

RESULTS = Path(__file__).resolve().parent / "results"


def worker_parser(doc: str | None, name: str, worker_args: int = 2) -> argparse.ArgumentParser:
    """The parser of a worker-style benchmark, before its own options.

    Parameters
    ----------
    doc : str
        The benchmark's module docstring (the ``--help`` text).
    name : str
        Default results path: ``benchmarks/results/<name>`` (``.csv`` and ``.md`` are added).
    worker_args : int
        How many values ``--worker`` (hidden: the child's side) takes.
    """
    ap = argparse.ArgumentParser(description=doc, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--out", default=str(RESULTS / name), help="results path without suffix (.csv, .md)")
    ap.add_argument("--worker", nargs=worker_args, help=argparse.SUPPRESS)
    return ap


def last_json(stdout: str) -> Any:
    """The worker's answer: its last line of output, as JSON (earlier lines are progress)."""
    return json.loads(stdout.strip().splitlines()[-1])
