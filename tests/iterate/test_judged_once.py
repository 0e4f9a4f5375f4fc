"""Each accepted step of a first-order backend has its bounds judged once (``MainPhase._accept`` reuses the
verdict ``_judge`` took): at 972,000 tets one verdict (the atoms' values, their SVDs, the content keys) was 1.6 s."""

from __future__ import annotations

import numpy as np

from singval.apps.deformation import deform
from singval.iterate import main
from singval.mesh import bar
from tests.solvers.admm.test_inexact import bend


def test_one_verdict_per_accepted_admm_step(monkeypatch):
    verdicts: list[float | None] = []
    real = main.breaks_bounds

    def counted(*args, **kwargs):
        verdicts.append(real(*args, **kwargs))
        return verdicts[-1]

    monkeypatch.setattr(main, "breaks_bounds", counted)
    V, T = bar(5, 2, 2)
    res = deform(V, T, bend(V), energy="arap", constraint="bcd", k=1.3, init="aaap", solver="SINGVAL_ADMM",
                 max_iters=6, tol=0.0)
    mains = [r for r in res.iterations if r["phase"] == "main"]
    assert len(mains) == 6 and res.status == "certified"
    assert len(verdicts) == len(mains)  # was 2 per step: _judge's and _accept's
    assert all(v is None for v in verdicts)
    A = res.certificate  # the final map, certified by numpy SVD: the verdict it was accepted on holds
    assert float(np.max(A.distortion)) <= 1.3 * (1 + 1e-4)
