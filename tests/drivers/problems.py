"""Small Dymos and mdo_ascent problems shared by the driver tests."""
from pathlib import Path

import numpy as np
import openmdao.api as om

from mdo_ascent.drivers import IpoptDriver

ROOT = Path(__file__).resolve().parents[2]


def brachistochrone(name, transcription='radau', num_segments=10, units=False, solver=True, **driver_options):
    """Dymos' brachistochrone with IpoptDriver, set up at its usual initial guess.

    units=True: the time in ms, x in cm and a final-speed constraint in ft/s with a ref (unit and driver
    scaling in the totals); solver: a model-level DirectSolver."""
    import dymos as dm
    from dymos.examples.brachistochrone import BrachistochroneODE
    p = om.Problem(model=om.Group(), name=name, reports=False)
    p.driver = IpoptDriver(print_results=False, **driver_options)
    tx = (dm.Radau if transcription == 'radau' else dm.GaussLobatto)(num_segments=num_segments)
    phase = p.model.add_subsystem('traj', dm.Trajectory()).add_phase(
        'phase0', dm.Phase(ode_class=BrachistochroneODE, transcription=tx))
    phase.set_time_options(fix_initial=True, duration_bounds=(0.5, 10), **(
        dict(duration_ref=2.0, units='ms') if units else {}))
    phase.add_state('x', fix_initial=True, fix_final=True, **(dict(ref=10.0, units='cm') if units else {}))
    phase.add_state('y', fix_initial=True, fix_final=True, **(dict(defect_ref=3.0) if units else {}))
    phase.add_state('v', fix_initial=True, fix_final=False)
    phase.add_control('theta', continuity=True, rate_continuity=True, units='deg', lower=0.01, upper=179.9)
    phase.add_parameter('g', units='m/s**2', val=9.80665, opt=False)
    if units:
        phase.add_boundary_constraint('v', loc='final', upper=100.0, units='ft/s', ref=7.0)
    phase.add_objective('time', loc='final', scaler=10)
    if solver:
        p.model.linear_solver = om.DirectSolver()
    p.setup()
    phase.set_time_val(initial=0.0, duration=2.0)
    phase.set_state_val('x', [0, 10])
    phase.set_state_val('y', [10, 5])
    phase.set_state_val('v', [0, 9.9])
    phase.set_control_val('theta', [5, 100.5])
    return p


def seed_at_start(name, num_segments=2):
    """The seed two-stage ascent (stability criterion on) after a zero-iteration IPOPT run: coloring and
    SparseTotals set up at the automatic guess."""
    from mdo_ascent import trajectory as T
    from mdo_ascent.mission import load_mission
    m = load_mission(ROOT / 'problems' / 'seed_two_stage.toml')
    prob = T.build_problem(m, num_segments=num_segments, name=name)
    T.set_initial_guess(prob, m)
    prob.driver.opt_settings['max_iter'] = 0
    prob.run_driver()
    return prob


def sparse_and_dense_totals(driver):
    """(grad, jac values) at the current point, by SparseTotals and by OpenMDAO's dense path."""
    x = driver._dv_array()
    sparse = driver._sparse_totals
    assert sparse is not None, 'SparseTotals does not apply'
    out = []
    for st in (sparse, None):
        driver._sparse_totals = st
        driver._x_jac = None
        driver._ensure_totals(x, record=False)
        out.append((driver._grad_f.copy(), driver._jac_buffer[:driver._jac_nnz_nl].copy()))
    driver._sparse_totals = sparse
    return out


def assert_same_totals(a, b):
    (ga, ja), (gb, jb) = a, b
    np.testing.assert_allclose(ga, gb, rtol=1e-12, atol=1e-15)
    np.testing.assert_allclose(ja, jb, rtol=1e-10, atol=1e-13 * np.max(np.abs(jb)))
