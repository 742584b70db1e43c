"""aero = "source": the data source's exact functions as the aero model (surrogates.source_aero)."""
import dataclasses
import sys
from pathlib import Path

import numpy as np
import openmdao.api as om
import pytest
from numpy.testing import assert_allclose

from mdo_ascent import adaptive as A
from mdo_ascent.components.aero import AnalyticAeroComp, seed_cd, seed_cl
from mdo_ascent.mission import MissionError, load_mission, mission_from_dict, mission_to_dict
from mdo_ascent.surrogates import AnalyticAeroSource, CachedAeroSource, TableAeroSource
from mdo_ascent.surrogates import user_sources as U
from mdo_ascent.surrogates.source_aero import SourceAeroComp, source_aero_factory

PROBLEMS = Path(__file__).resolve().parents[2] / "problems"
SEED = PROBLEMS / "seed_two_stage.toml"


def _prob(fn, nn=7):
    p = om.Problem()
    p.model.add_subsystem("aero", SourceAeroComp(num_nodes=nn, function=fn, output_cl_derivatives=True),
                          promotes=["*"])
    p.setup(force_alloc_complex=True)
    p.set_val("mach", np.linspace(0.1, 4.5, nn))
    p.set_val("alpha", np.radians(np.linspace(-3.0, 40.0, nn)))
    p.run_model()
    return p


def test_source_comp_matches_the_analytic_component_and_its_partials():
    nn = 7
    p = _prob(AnalyticAeroSource.truth, nn)
    ref = om.Problem()
    ref.model.add_subsystem("aero", AnalyticAeroComp(num_nodes=nn, output_cl_derivatives=True), promotes=["*"])
    ref.setup()
    ref.set_val("mach", p.get_val("mach"))
    ref.set_val("alpha", p.get_val("alpha"))
    ref.run_model()
    for k in ("CD", "CL", "CL_mach", "CL_alpha"):
        assert_allclose(p.get_val(k), ref.get_val(k), rtol=1e-13, atol=1e-15)
    jac, jref = p.compute_totals(["CD", "CL", "CL_mach", "CL_alpha"], ["mach", "alpha"]), \
        ref.compute_totals(["CD", "CL", "CL_mach", "CL_alpha"], ["mach", "alpha"])
    for key, j in jac.items():
        exact = jref[key]
        tol = 1e-12 if key[0] in ("CD", "CL") else 1e-7           # complex step; central differences
        assert_allclose(np.diag(j), np.diag(exact), rtol=tol, atol=tol * np.max(np.abs(exact)))


def test_source_comp_check_partials_on_the_second_truth():
    sys.path.insert(0, str(PROBLEMS))
    try:
        import stand_in_cfd
    finally:
        sys.path.remove(str(PROBLEMS))
    p = _prob(stand_in_cfd.aero)
    data = p.check_partials(method="fd", step=1e-7, form="central", out_stream=None)
    for key, d in data["aero"].items():
        fd, an = d["J_fd"], d["J_fwd"]
        assert_allclose(an, fd, rtol=1e-5, atol=1e-6 * max(1.0, np.max(np.abs(fd))), err_msg=str(key))
    assert np.all(p.get_val("CD") > 0.2)


def test_factory_needs_exact_functions(tmp_path):
    f = source_aero_factory(AnalyticAeroSource())
    assert isinstance(f(3), SourceAeroComp)
    csv = tmp_path / "a.csv"
    csv.write_text("mach,alpha_deg,CD,CL\n0.5,1,0.3,0.1\n1.0,2,0.4,0.2\n")
    with pytest.raises(ValueError, match="aero = \"source\" needs"):
        source_aero_factory(TableAeroSource(csv))
    with pytest.raises(ValueError, match="CommandAeroSource"):
        source_aero_factory(CachedAeroSource(U.CommandAeroSource(["x"], tmp_path), csv))
    assert source_aero_factory(CachedAeroSource(AnalyticAeroSource(), csv)).function is AnalyticAeroSource.truth


def test_mission_refuses_source_aero_with_a_command_or_table():
    d = mission_to_dict(load_mission(SEED))
    d["ladder"][0]["aero"] = "source"
    assert mission_from_dict(d).ladder[0].aero == "source"
    d["surrogates"]["aero"].update(source="command", command=["cfd", "{mach}"])
    with pytest.raises(MissionError, match=r"ladder\[0\]\.aero = 'source'"):
        mission_from_dict(d)


def test_source_aero_level_is_the_analytic_nlp():
    """With the analytic source, aero = "source" flies seed eqs. 13-14 through complex step: the level's
    problem has the objective, constraints and total derivatives of the aero = "analytic" one."""
    m = load_mission(SEED)
    m = dataclasses.replace(m, grid=dataclasses.replace(m.grid, num_segments=2))
    probs = {}
    for aero in ("analytic", "source"):
        lm = A.level_mission(m, dataclasses.replace(m.ladder[0], aero=aero))
        f = source_aero_factory(AnalyticAeroSource()) if aero == "source" else None
        p = A.build_level_problem(lm, num_segments=2, aero_factory=f, name=f"src_nlp_{aero}")
        p.run_model()
        probs[aero] = p
    pa, ps = probs["analytic"], probs["source"]
    assert any(isinstance(s, SourceAeroComp) for s in ps.model.system_iter(recurse=True))
    ca, cs = pa.driver.get_constraint_values(), ps.driver.get_constraint_values()
    for k in ca:
        assert_allclose(cs[k], ca[k], rtol=1e-12, atol=1e-12, err_msg=k)
    ta, ts = pa.compute_totals(), ps.compute_totals()
    for k in ta:
        assert_allclose(ts[k], ta[k], rtol=1e-8, atol=1e-8 * max(1.0, np.max(np.abs(ta[k]))), err_msg=str(k))
    for p in probs.values():
        p.cleanup()


def test_ladder_runs_a_source_aero_level():
    m = load_mission(SEED)
    lv = dataclasses.replace(m.ladder[0], name="x", aero="source")
    m = dataclasses.replace(m, ladder=[lv], grid=dataclasses.replace(m.grid, num_segments=2),
                            optimizer=dataclasses.replace(m.optimizer, max_iter=3))
    sol = A.run_ladder(m, source=AnalyticAeroSource(), name="src_aero_ladder").solution
    rec = sol.extra["levels"][0]
    assert rec["physics"]["aero"] == "source" and rec["n_aero_samples"] == 0
    ts = sol.timeseries
    assert_allclose(np.asarray(ts["CD"]).ravel(), seed_cd(np.asarray(ts["mach"]).ravel(),
                                                           np.asarray(ts["alpha"]).ravel()), rtol=1e-10)
