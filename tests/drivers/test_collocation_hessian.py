"""The exact Hessian of a Radau NLP from its ODEs' per-node second derivatives (``hessian='collocation'``,
drivers/_collocation_hessian.py): its values against the colored finite differences of the Lagrangian
gradient ('fd-colored', a different method on the whole model), the adjoint it starts from, solves with it,
where it does not apply, and its reuse in a re-solve."""
import numpy as np
import pytest
from openmdao.utils.assert_utils import assert_near_equal
from scipy.sparse import coo_matrix

from mdo_ascent.drivers._collocation_hessian import CollocationHessian, NotApplicable, _PhaseODE, vector_positions
from mdo_ascent.drivers._hessian import LagrangianHessian

from .problems import ROOT, brachistochrone


def _dense(hess, values, n):
    rows, cols = hess.hessianstructure()
    assert np.all(rows >= cols)
    return coo_matrix((values, (rows, cols)), shape=(n, n)).toarray()


def _compare_with_fd_colored(p, seed=0):
    """Both Hessians at the driver's current point for random multipliers: (collocation, fd-colored, driver)."""
    d = p.driver
    x = d._dv_array()
    lam = np.random.default_rng(seed).normal(size=d._m)
    d._ensure_totals(x)
    ch, fh = CollocationHessian(d), LagrangianHessian(d)
    h1 = _dense(ch, ch.hessian(x, lam, 0.7), d._n)
    h2 = _dense(fh, fh.hessian(x, lam, 0.7), d._n)
    return h1, h2, d, ch, x, lam


def _delta3(num_segments, name, **options):
    from mdo_ascent import trajectory as T
    from mdo_ascent.mission import load_mission
    m = load_mission(ROOT / 'problems' / 'delta3_gto.toml')
    m.constraints.vertical_liftoff = False
    m.optimizer.options.update(options)
    return m, T.build_problem(m, num_segments=num_segments, name=name)


def test_brachistochrone_hessian_equals_central_differences_with_units_and_scaling():
    """Brachistochrone (trigonometric ODE, free duration with a ref, the time in ms, x in cm, a boundary
    constraint in ft/s with a ref): every entry as central differences of the whole model's Lagrangian
    gradient (J^T lambda from the colored totals) give it, the duration's row and column included."""
    p = brachistochrone('brach_colloc_h', units=True)
    p.driver.opt_settings['max_iter'] = 4          # a point off the guess, not the optimum
    p.run_driver()
    d = p.driver
    x = d._dv_array()
    lam = np.random.default_rng(0).normal(size=d._m)
    d._ensure_totals(x)
    ch = CollocationHessian(d)
    h1 = _dense(ch, ch.hessian(x, lam, 0.7), d._n)
    grad = LagrangianHessian(d)._grad_lagrangian
    ref = np.zeros((d._n, d._n))
    for j in range(d._n):
        h = 1e-5 * max(1.0, abs(x[j]))
        xp, xm = x.copy(), x.copy()
        xp[j] += h
        xm[j] -= h
        ref[:, j] = (grad(xp, lam[:d._m_nl], 0.7, False) - grad(xm, lam[:d._m_nl], 0.7, False)) / (2 * h)
    ref = np.tril(0.5 * (ref + ref.T))
    scale = np.abs(ref).max()
    assert scale > 0.0
    assert np.max(np.abs(h1 - ref)) < 1e-5 * scale
    col = d._dv_slices['traj.phase0.t_duration'].start
    full1, full_ref = h1 + np.tril(h1, -1).T, ref + np.tril(ref, -1).T
    assert np.abs(full_ref[:, col]).max() > 1e-2 * scale
    assert np.max(np.abs(full1[:, col] - full_ref[:, col])) < 1e-5 * np.abs(full_ref[:, col]).max()


def test_delta3_hessian_and_adjoint():
    """Delta III (four phases, free last duration, orbital-element boundary constraints): the adjoint of the
    Lagrangian at the design variables is J^T lambda (the colored totals), and the Hessian equals
    'fd-colored' with fewer structural nonzeros (per node instead of per segment)."""
    _, p = _delta3(2, 'd3_colloc_h')
    p.driver.opt_settings['max_iter'] = 5
    p.run_driver()
    h1, h2, d, ch, x, lam = _compare_with_fd_colored(p)
    assert np.max(np.abs(h1 - h2)) < 1e-5 * np.abs(h2).max()
    assert ch.nnz < LagrangianHessian(d)._hrows.size
    phi, _ = ch.adjoint(lam[:d._m_nl], 0.7)
    grad = np.zeros(d._n)
    for name, sl in d._dv_slices.items():
        meta = d._designvars[name]
        grad[sl] = phi[vector_positions(p.model, meta)] / np.broadcast_to(meta['total_scaler'] if meta['total_scaler'] is not None else 1.0,
                                              (sl.stop - sl.start,))
    expected = LagrangianHessian(d)._grad_lagrangian(x, lam[:d._m_nl], 0.7, record=False)
    assert_near_equal(grad, expected, 1e-10)


def test_delta3_solved_with_the_collocation_hessian():
    """Delta III on 5 segments converges to the published optimum with it (IPOPT's full tolerance: no
    'acceptable' exit needed)."""
    from mdo_ascent import trajectory as T
    from tests.test_trajectory import DELTA3_FINAL_MASS
    m, _ = _delta3(5, 'd3_colloc_unused', hessian='collocation')
    sol = T.solve(m, grids=[5], simulate=False, name='d3_colloc_solve', keep_problem=True)
    assert sol.converged, sol.message
    assert sol.final_mass == pytest.approx(DELTA3_FINAL_MASS, rel=1e-4)
    assert sol.extra['problem'].driver.hessian_used == 'collocation'


def test_reentry_spherical_hessian_equals_fd_colored():
    """Betts' shuttle reentry in spherical states (another ODE: atmosphere, heating, great-circle range;
    the final state fixed): the same entries as 'fd-colored'."""
    from mdo_ascent.mission import load_reentry_mission
    from mdo_ascent.reentry import build_problem
    m = load_reentry_mission(ROOT / 'problems' / 'shuttle_reentry.toml')
    p = build_problem(m, num_segments=4)
    p.driver.opt_settings['max_iter'] = 3
    p.run_driver()
    h1, h2, *_ = _compare_with_fd_colored(p, seed=1)
    assert np.max(np.abs(h1 - h2)) < 1e-5 * np.abs(h2).max()


def test_kriging_ascent_hessian_and_the_copys_switches():
    """The seed ascent without its stability criterion, C_D and C_L from Kriging surfaces (12 samples): the model's
    Kriging component computes no variance (nothing reads s': `unread_std_off`), nor does its stacked copy
    (the switch is mirrored: the variance was about a fifth of the seed's Hessian); the Hessian equals
    fd-colored's (forward differences: to 1e-4 of the largest entry)."""
    from mdo_ascent import adaptive as A
    from mdo_ascent import trajectory as T
    from mdo_ascent.mission import load_mission
    from mdo_ascent.surrogates import AeroSurrogate, KrigingAeroComp
    m = load_mission(ROOT / 'problems' / 'seed_two_stage.toml')
    m.constraints.stability = []
    a = m.surrogates.aero
    sur = AeroSurrogate.from_source(A.aero_source(m), n=12, seed=1, tune=False,
                                    bounds=((a.mach_min, a.mach_max), (a.alpha_min, a.alpha_max)))
    p = T.build_problem(m, num_segments=2, name='seed_kriging_colloc', aero_factory=A.kriging_aero_factory(sur))
    T.set_initial_guess(p, m)
    p.driver.opt_settings['max_iter'] = 0
    p.run_driver()
    h1, h2, _, ch, _, _ = _compare_with_fd_colored(p)
    model_std = [c.options['std'] for c in p.model.system_iter(recurse=True, typ=KrigingAeroComp)]
    copy_std = [c.options['std'] for c in ch._q.model.system_iter(recurse=True, typ=KrigingAeroComp)]
    assert len(model_std) == len(copy_std) == 3 and not any(model_std) and not any(copy_std)
    assert np.max(np.abs(h1 - h2)) <= 1e-4 * np.max(np.abs(h2))


def test_where_it_does_not_apply():
    """Gauss-Lobatto (its states at the collocation nodes depend on the ODE rates): 'collocation' raises a
    ValueError saying why, 'auto' runs with L-BFGS and says why; a model-level linear solver without a
    factorisation does not apply either."""
    p = brachistochrone('brach_colloc_gl', transcription='gl', hessian='collocation')
    with pytest.raises(ValueError, match="hessian='collocation' does not apply to this model: .*not Radau"):
        p.run_driver()
    p = brachistochrone('brach_colloc_gl_auto', transcription='gl', hessian='auto')
    assert p.run_driver().success
    assert p.driver.hessian_used == 'limited-memory' and 'not Radau' in p.driver.hessian_note
    p = brachistochrone('brach_colloc_nosolver', solver=False, hessian='auto')
    assert p.run_driver().success
    assert p.driver.hessian_used == 'limited-memory' and 'factorisation' in p.driver.hessian_note


def test_a_nonlinear_component_outside_the_odes_is_refused():
    """The seed ascent's stability criterion W (a component after the trajectory, coupling the nodes of a
    phase through its time window) is outside what the Hessian covers: NotApplicable names it."""
    from .problems import seed_at_start
    p = seed_at_start('seed_colloc_refused', num_segments=2)
    with pytest.raises(NotApplicable, match='StabilityComp'):
        CollocationHessian(p.driver)


def test_auto_solves_and_a_resolve_reuses_the_hessian(monkeypatch):
    """'auto' uses the collocation Hessian on the brachistochrone (optimum 1.8016 s); a re-solve of the same
    set-up problem keeps it (no second stacked problem); a stacked copy that does not reproduce the model's
    ODE is rebuilt once, then refused with a RuntimeError."""
    p = brachistochrone('brach_colloc_auto', hessian='auto')
    assert p.run_driver().success
    assert p.driver.hessian_used == 'collocation' and p.driver.hessian_note is None
    assert_near_equal(p.get_val('traj.phase0.timeseries.time')[-1, 0], 1.8016, 1e-3)
    first = p.driver._hess
    p.set_val('traj.phase0.t_duration', 1.05 * p.get_val('traj.phase0.t_duration'))
    assert p.run_driver().success
    assert p.driver.structure_reused and p.driver._hess is first
    assert_near_equal(p.get_val('traj.phase0.timeseries.time')[-1, 0], 1.8016, 1e-3)
    monkeypatch.setattr(_PhaseODE, 'matches', lambda self, out, rtol=1e-8: False)
    p.set_val('traj.phase0.t_duration', 1.05 * p.get_val('traj.phase0.t_duration'))
    with pytest.raises(RuntimeError, match='does not reproduce'):
        p.run_driver()


def test_mission_files_choose_the_hessian():
    """``[optimizer] hessian`` reaches the driver: Delta III's file sets 'collocation', an ascent file without
    it gets L-BFGS, the spherical reentry defaults to 'auto', the ECI reentry to 'fd-colored' with its monotone
    barrier unless the file names a Hessian; an unknown value is refused at load."""
    import dataclasses
    from mdo_ascent import reentry
    from mdo_ascent import trajectory as T
    from mdo_ascent.mission import MissionError, load_mission, load_reentry_mission, mission_from_dict
    d3 = load_mission(ROOT / 'problems' / 'delta3_gto.toml')
    assert d3.optimizer.hessian == 'collocation'
    assert T.problem._make_driver(d3).options['hessian'] == 'collocation'
    seed = load_mission(ROOT / 'problems' / 'seed_two_stage.toml')
    assert seed.optimizer.hessian is None and T.problem._make_driver(seed).options['hessian'] == 'limited-memory'
    sr = load_reentry_mission(ROOT / 'problems' / 'shuttle_reentry.toml')
    assert reentry.problem._make_driver(sr).options['hessian'] == 'auto'
    eci = dataclasses.replace(sr, states='eci')
    drv = reentry.problem._make_driver(eci)
    assert drv.options['hessian'] == 'fd-colored' and drv.opt_settings['mu_strategy'] == 'monotone'
    chosen = dataclasses.replace(eci, optimizer=dataclasses.replace(eci.optimizer, hessian='collocation'))
    drv = reentry.problem._make_driver(chosen)
    assert drv.options['hessian'] == 'collocation' and 'mu_strategy' not in drv.opt_settings
    import tomllib
    raw = tomllib.loads((ROOT / 'problems' / 'delta3_gto.toml').read_text())
    raw['optimizer']['hessian'] = 'exact'
    with pytest.raises(MissionError, match='optimizer.hessian'):
        mission_from_dict(raw, source=str(ROOT / 'problems' / 'delta3_gto.toml'))


def test_an_interrupt_in_the_hessian_stops_the_run(monkeypatch):
    """A KeyboardInterrupt (the CLI's SIGINT; its SIGTERM alike) raised while the Hessian is computed stops IPOPT
    and reaches the caller: cyipopt's own Hessian callback would swallow it and let IPOPT run on."""
    from mdo_ascent.drivers import _collocation_hessian as CH
    calls = []
    original = CH.CollocationHessian._run_stack

    def interrupted(self):
        calls.append(1)
        if len(calls) == 3:
            raise KeyboardInterrupt()
        return original(self)
    monkeypatch.setattr(CH.CollocationHessian, '_run_stack', interrupted)
    p = brachistochrone('brach_colloc_kbi', hessian='collocation')
    with pytest.raises(KeyboardInterrupt):
        p.run_driver()
    assert len(calls) == 3          # no Hessian after the interrupt: IPOPT stopped at once
