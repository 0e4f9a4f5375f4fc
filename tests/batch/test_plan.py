"""Planning: the cartesian product, stable identity keys, sweep parsing and its errors (no runs)."""

from __future__ import annotations

import pytest

from singval.errors import ConfigError
from singval.runs.batch.plan import parse_list, parse_sweep, plan_batch, run_key

from .conftest import BAR, ROOT, SQUARE

TINY_OV = ["mesh.counts=[5,2,2]", "loop.max_iters=3"]


def test_cartesian_product_order_and_folders():
    specs = plan_batch([BAR, ROOT / "configs" / "bar_aaap_bcd.yaml"], solvers=["SCS", "CLARABEL"],
                       sweeps=["constraints.0.k=1.5,2,3"], overrides=TINY_OV)
    assert len(specs) == 2 * 3 * 2
    assert len({s.key for s in specs}) == 12 and len({s.folder for s in specs}) == 12
    first = specs[:6]
    assert [s.name for s in first] == ["bar_arap_bcd"] * 6
    assert [(s.sweep["constraints.0.k"], s.solver) for s in first] == [
        (1.5, "SCS"), (1.5, "CLARABEL"), (2, "SCS"), (2, "CLARABEL"), (3, "SCS"), (3, "CLARABEL")]
    s = first[2]
    assert s.resolved["constraints"][0]["k"] == 2.0 and s.resolved["solver"]["name"] == "SCS"
    assert s.resolved["mesh"]["counts"] == [5, 2, 2]
    assert s.folder.startswith("bar_arap_bcd-k2-SCS-default-") and s.folder.endswith(s.key[:10])
    # the same problem for both solvers, another problem for another k
    assert first[2].problem == first[3].problem != first[4].problem


def test_keys_stable_and_sensitive():
    a = plan_batch([BAR], solvers=["SCS"], sweeps=["constraints.0.k=2"], overrides=TINY_OV)
    b = plan_batch([str(BAR)], solvers=["scs"], sweeps=["constraints.0.k=2.0"], overrides=TINY_OV)
    assert [s.key for s in a] == [s.key for s in b]  # same resolved config: same key (2 == 2.0, scs == SCS)
    c = plan_batch([BAR], solvers=["SCS"], sweeps=["constraints.0.k=2"], overrides=TINY_OV, presets=["high"])
    assert c[0].key != a[0].key and c[0].problem == a[0].problem
    r = a[0].resolved
    assert run_key(r, "SCS", "default", version="0.1.0") != run_key(r, "SCS", "default", version="9.9.9")


def test_duplicates_dropped_and_defaults():
    specs = plan_batch([BAR, BAR], overrides=TINY_OV)
    assert len(specs) == 1 and specs[0].solver == "auto" and specs[0].preset == "default"


def test_sweep_parsing():
    assert parse_sweep("constraints.0.k=1.5,2,3").values == (1.5, 2, 3)
    assert parse_sweep("mesh.counts=[15,3,3],[30,5,5]").values == ([15, 3, 3], [30, 5, 5])
    assert parse_sweep("mesh.counts=[15,3,3];[30,5,5]").values == ([15, 3, 3], [30, 5, 5])
    assert parse_sweep("solver.name=SCS,CLARABEL").values == ("SCS", "CLARABEL")
    assert parse_sweep("loop.tol=null,1.0e-6").values == (None, 1e-6)
    for bad in ("constraints.0.k", "constraints.0.k=", "constraints.0.k=1,,2", "k=1,1", "x=[1,2"):
        with pytest.raises(ConfigError):
            parse_sweep(bad)
    assert parse_list(["SCS,CLARABEL", "SCS"]) == ["SCS", "CLARABEL"]


def test_missing_sweep_key_names_key_and_config():
    arap = ROOT / "configs" / "bar_arap.yaml"
    with pytest.raises(ConfigError) as e:
        plan_batch([BAR, arap], sweeps=["constraints.0.k=2,3"])
    assert "constraints.0.k" in str(e.value) and str(arap) in str(e.value) and "--skip-missing" in str(e.value)
    with pytest.raises(ConfigError, match="k0"):
        plan_batch([BAR], sweeps=["k0=2,3"])
    notes: list[str] = []
    specs = plan_batch([BAR, arap, SQUARE], sweeps=["constraints.0.k=2,3"], skip_missing=True, warn=notes)
    assert {s.name for s in specs} == {"bar_arap_bcd"} and len(notes) == 2
    # a key the schema knows but the YAML omits (filled by its default) can be swept
    assert len(plan_batch([BAR], sweeps=["loop.tol=1e-4,1e-5"])) == 2


def test_bad_inputs():
    with pytest.raises(ConfigError, match="preset"):
        plan_batch([BAR], presets=["medium"])
    with pytest.raises(ConfigError, match="swept twice"):
        plan_batch([BAR], sweeps=["constraints.0.k=2", "constraints.0.k=3"])
    with pytest.raises(ConfigError, match="Input should be greater than or equal to 1"):
        plan_batch([BAR], sweeps=["constraints.0.k=0.5"])
