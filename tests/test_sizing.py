"""Stage sizing (mdo_ascent.sizing) and the sizing-trajectory coupling (problems/sizing_study.py)."""
import importlib.util
import inspect
from pathlib import Path

import numpy as np
import openmdao.api as om
import pytest
from numpy.testing import assert_allclose
from openmdao.utils.assert_utils import assert_check_partials

from mdo_ascent import sizing as S
from mdo_ascent import trajectory as T
from mdo_ascent.mission import load_mission

ROOT = Path(__file__).resolve().parents[1]
SEED = ROOT / "problems" / "seed_two_stage.toml"


def _group_problem(name, mission=None):
    m = mission or load_mission(SEED)
    stages = S.seed_stage_mers(m)
    drops, kept, fixed_mass, fixed_dry = S.sizing_layout(m, stages)
    p = om.Problem(name=name, reports=False)
    p.model.add_subsystem("sizing", S.StageSizingGroup(stages=stages, drops=drops, kept=kept, fixed_mass=fixed_mass,
                                                       fixed_dry=fixed_dry), promotes=["*"])
    p.setup(force_alloc_complex=True)
    return p, m, stages


def test_seed_mers_reproduce_the_baseline_vehicle():
    p, m, stages = _group_problem("t_sizing_baseline")
    for s in stages:
        e = m.vehicle.engines[s.name]
        p.set_val(f"m_prop_{s.name}", e.propellant_mass)
    p.set_val("payload", m.vehicle.payload_mass)
    p.set_val("m_final", 9912.0)
    p.run_model()
    for s in stages:
        e = m.vehicle.engines[s.name]
        assert p.get_val(f"m_dry_{s.name}")[0] == pytest.approx(e.dry_mass, rel=1e-12)
        assert p.get_val(f"t_burn_{s.name}")[0] == pytest.approx(e.burn_time, rel=1e-12)
    assert p.get_val("m_liftoff")[0] == pytest.approx(m.vehicle.gross_mass, rel=1e-12)    # 242000 kg
    assert p.get_val("m_drop_staging")[0] == pytest.approx(14000.0)                        # stage-1 dry mass
    assert p.get_val("leftover")[0] == pytest.approx(9912.0 - 4500.0 - 3500.0)             # stage 2 kept


def test_mer_values_by_hand_and_partials():
    p, m, stages = _group_problem("t_sizing_partials")
    rng = np.random.default_rng(3)
    for _ in range(3):
        props = {s.name: s.m_prop_ref * rng.uniform(0.6, 1.4) for s in stages}
        for k, v in props.items():
            p.set_val(f"m_prop_{k}", v)
        p.set_val("payload", rng.uniform(2e3, 8e3))
        p.set_val("m_final", rng.uniform(8e3, 12e3))
        p.run_model()
        s1, s2 = stages
        # hand calculation: stage 1 f = 0.05, m_fixed = 14000 - 0.05 * 180000 = 5000 kg
        assert p.get_val("m_dry_stage1")[0] == pytest.approx(5000.0 + 0.05 * props["stage1"], rel=1e-14)
        assert p.get_val("t_burn_stage2")[0] == pytest.approx(props["stage2"] / m.vehicle.engines["stage2"].mdot)
        gross = p.get_val("payload")[0] + sum(props[s.name] + p.get_val(f"m_dry_{s.name}")[0] for s in stages)
        assert p.get_val("m_liftoff")[0] == pytest.approx(gross, rel=1e-14)
        data = p.check_partials(method="cs", out_stream=None)
        assert_check_partials(data, atol=1e-10, rtol=1e-10)


@pytest.mark.parametrize("bad", [dict(mdot=0.0), dict(f_prop=-0.1)])
def test_bad_stage_data(bad):
    kw = dict(name="s", f_prop=0.05, m_fixed=1000.0, mdot=100.0)
    kw.update(bad)
    p = om.Problem(name=f"t_sizing_bad_{list(bad)[0]}", reports=False)
    p.model.add_subsystem("mer", S.StructuralMassComp(stages=[S.StageMER(**kw)]))
    with pytest.raises(ValueError, match="stages"):
        p.setup()


def test_seed_mers_reject_a_negative_fixed_mass():
    with pytest.raises(ValueError, match="negative fixed mass"):
        S.seed_stage_mers(load_mission(SEED), f_prop={"stage1": 0.5})
