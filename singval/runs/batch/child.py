"""One batch run in its own process: ``python -m singval.runs.batch.child`` (used by the executors).

Protocol: the parent writes one JSON line on the child's stdin::

    {"spec": RunSpec.to_json(), "out": "/abs/run/folder", "force": false, "result": "/abs/result.json"}

and keeps stdin open. The child runs :func:`singval.runs.run_config` into ``out`` and writes the
row fields of the run (status, objective, certificate, times, ...) as JSON to ``result``
(atomically), then exits 0. When stdin reaches end-of-file before the run is over (the parent
died, e.g. ``kill -9`` of the batch), the child interrupts itself: the run's staging folder is
removed and nothing is written. A crash (segfault, out of memory) leaves no ``result`` file; the
parent records the run as ``crashed`` with the exit code. SIGINT and SIGTERM interrupt the run the
same way (whatever the shell that started the batch ignored), exit code 130, nothing recorded.
"""

from __future__ import annotations

import json
import logging
import os
import signal
import sys
import threading
import time
import traceback
from pathlib import Path
from typing import Any

__all__ = ["fields_from_folder", "main", "read_message", "run_spec"]

log = logging.getLogger(__name__)

#: Seconds the child waits for its run to stop after the parent went away, before exiting hard.
ORPHAN_GRACE = 5.0


def _remove_staging(out: str | None) -> None:
    """Remove the staging folders of the run whose destination is ``out`` (``.<name>.partial-*``)."""
    if not out:
        return
    import shutil

    from singval.runs.folder import staging_folders

    for p in staging_folders(out):
        shutil.rmtree(p, ignore_errors=True)


def _watch_parent(stream, out: str | None = None) -> None:
    """Block until the parent closes our stdin; then stop the run (softly, then hard).

    The soft stop is a SIGTERM to this process, which :func:`singval.runs.signals.restore_interrupt`
    turned into ``KeyboardInterrupt`` whatever the disposition inherited from the shell (under
    ``nohup`` or ``&`` SIGINT is ignored). If the run has not stopped after :data:`ORPHAN_GRACE`
    seconds (e.g. inside a long solver call), its staging folder is removed here and the process exits.
    """
    try:
        while stream.read(65536):
            pass
    except (OSError, ValueError):
        pass
    os.kill(os.getpid(), signal.SIGTERM)
    time.sleep(ORPHAN_GRACE)
    _remove_staging(out)
    os._exit(70)


def _percentiles(folder: Path) -> list[float] | None:
    try:
        import meshio
        import numpy as np

        m = meshio.read(folder / "mesh.vtu")
        d = np.concatenate([np.asarray(b, float).ravel() for b in m.cell_data.get("distortion", [])])
        d = d[np.isfinite(d)]
        if not d.size:
            return None
        return [float(x) for x in np.percentile(d, np.arange(101))]
    except Exception as exc:  # a missing picture of the distribution does not fail the run
        log.warning("no distortion percentiles for %s: %s", folder, exc)
        return None


def fields_from_folder(folder: Path) -> dict[str, Any]:
    """Row fields from a run folder's ``result.json`` (and ``mesh.vtu`` for the distortion percentiles)."""
    folder = Path(folder)
    rec = json.loads((folder / "result.json").read_text(encoding="utf-8"))
    cert = rec.get("certificate") or {}
    totals = rec.get("totals") or {}
    mesh = rec.get("mesh") or {}
    solver = rec.get("solver") or {}
    err = rec.get("error") or {}
    bound = rec.get("distortion_bound") or {}
    files = rec.get("files") or []
    out = {
        "status": rec.get("status"),
        "exit_code": rec.get("exit_code"),
        "message": rec.get("message"),
        "objective": rec.get("objective"),
        "iterations": rec.get("iterations"),
        "solves": totals.get("solves"),
        "solver_iterations": totals.get("solver_iterations"),
        "compile_time": totals.get("compile_time"),
        "solve_time": totals.get("solve_time"),
        "total_time": totals.get("wall_time"),
        "solver": solver.get("name"),
        "solver_version": solver.get("version"),
        "dim": mesh.get("dim"),
        "n_vertices": mesh.get("n_vertices"),
        "n_elements": mesh.get("n_elements"),
        "certified": (1 if cert.get("ok") else 0) if cert else None,
        "max_distortion": cert.get("max_distortion"),
        "max_sigma_max": cert.get("max_sigma_max"),
        "min_sigma_min": cert.get("min_sigma_min"),
        "flips": cert.get("flips"),
        "worst_violation": cert.get("worst_violation"),
        "distortion_bound": bound.get("value"),
        "certificate": {k: v for k, v in cert.items() if k != "app_reported"} if cert else None,
        "error": err.get("message"),
        "started": rec.get("started"),
        "render_path": str(folder / "render.png") if "render.png" in files else None,
        "output_path": str(folder),
    }
    if "mesh.vtu" in files:
        out["distortion_percentiles"] = _percentiles(folder)
    return out


def _settings(solver: str | None, preset: str, options: dict | None) -> dict:
    from singval.solvers.presets import preset_options

    s: dict[str, Any] = {}
    if solver:
        try:
            s.update(preset_options(solver, preset))
        except Exception as exc:  # unknown preset table: the solver's own defaults
            log.debug("no preset table: %s", exc)
    s.update(options or {})
    return s


def run_spec(spec_data: dict, out: str, force: bool) -> dict[str, Any]:
    """Run one planned run in this process; returns the row fields (status ``error`` on a bug)."""
    from singval.config import config_dict, load_config
    from singval.errors import OutputError
    from singval.runs import run_config
    from singval.runs.batch.plan import RunSpec, run_key

    spec = RunSpec.from_json(spec_data)
    fields: dict[str, Any]
    try:
        cfg = load_config(spec.config, overrides=list(spec.overrides))
        resolved = config_dict(cfg)
        if run_key(resolved, spec.solver, spec.preset) != spec.key:
            raise RuntimeError(f"{spec.config} changed since the batch was planned (its run key differs); rerun "
                               "the batch")
        outcome = run_config(spec.config, out=out, overrides=list(spec.overrides), force=force, quiet=True)
        if outcome.out_dir is not None and (Path(outcome.out_dir) / "result.json").is_file():
            fields = fields_from_folder(Path(outcome.out_dir))
        else:
            fields = {"status": outcome.status, "exit_code": outcome.exit_code, "message": outcome.message,
                      "error": outcome.message, "output_path": None}
        fields["settings"] = _settings(fields.get("solver") or (None if spec.solver == "auto" else spec.solver),
                                       spec.preset, cfg.solver.options)
    except KeyboardInterrupt:
        raise
    except OutputError as exc:  # full / read-only file system: recorded as an error, --retry-failed reruns it
        fields = {"status": "error", "exit_code": 2, "message": str(exc), "error": str(exc), "output_path": None}
    except Exception as exc:  # a bug: record it, the batch goes on
        tb = traceback.format_exc()
        log.error("run %s failed:\n%s", spec.label, tb)
        fields = {"status": "error", "exit_code": 1, "message": f"{type(exc).__name__}: {exc}",
                  "error": f"{type(exc).__name__}: {exc}\n{tb[-4000:]}", "output_path": None}
    import socket

    fields["host"] = socket.gethostname()
    fields["finished"] = time.strftime("%Y-%m-%dT%H:%M:%S%z")
    return fields


def _write_json(path: Path, data: Any) -> None:
    from singval.runs.outputs import write_json

    write_json(path, data)


def read_message() -> dict | None:
    """The run message (first line of stdin), or None."""
    line = sys.stdin.readline()
    return json.loads(line) if line.strip() else None


def main(argv: list[str] | None = None, *, message: dict | None = None) -> int:
    """Entry point of the child process (``message``: already read from stdin, e.g. by a wrapper)."""
    os.environ.setdefault("MPLBACKEND", "Agg")
    os.environ.setdefault("PYVISTA_OFF_SCREEN", "true")
    logging.basicConfig(level=logging.WARNING, stream=sys.stderr,
                        format="%(asctime)s %(levelname)s %(name)s: %(message)s")
    from singval.runs.signals import interrupts_unwrapped, restore_interrupt

    restore_interrupt()  # SIGINT / SIGTERM -> KeyboardInterrupt, whatever the shell that started the batch did
    msg = message if message is not None else read_message()
    if msg is None:
        print("singval batch child: no run on stdin", file=sys.stderr)
        return 2
    threading.Thread(target=_watch_parent, args=(sys.stdin, msg.get("out")), daemon=True,
                     name="parent-watch").start()
    try:
        with interrupts_unwrapped():
            fields = run_spec(msg["spec"], msg["out"], bool(msg.get("force")))
    except KeyboardInterrupt as exc:
        _remove_staging(msg.get("out"))
        print(f"singval batch child: interrupted ({exc or 'SIGINT'}); nothing recorded", file=sys.stderr)
        return 130
    _write_json(Path(msg["result"]), fields)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
