"""Tests of mdo_ascent.drivers.IpoptDriver and make_driver."""
import importlib.util
import os

import numpy as np
import openmdao.api as om
import pytest
from openmdao.core.analysis_error import AnalysisError
from openmdao.utils.assert_utils import assert_near_equal

from mdo_ascent.drivers import IpoptDriver, make_driver
from mdo_ascent.drivers.ipopt import DEFAULT_OPT_SETTINGS

from .problems import brachistochrone

HERE = os.path.dirname(os.path.abspath(__file__))


def _bench():
    """The bench/drivers.py module (problem builders shared with the benchmark)."""
    path = os.path.join(HERE, '..', '..', 'bench', 'drivers.py')
    spec = importlib.util.spec_from_file_location('bench_drivers', path)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


# ----------------------------------------------------------------------------------------------
# Hock-Schittkowski 71
# ----------------------------------------------------------------------------------------------
HS71_F = 17.0140173
HS71_X = np.array([1.0, 4.74299963, 3.82114998, 1.37940829])


class HS71(om.ExplicitComponent):
    """min x0 x3 (x0+x1+x2) + x2 s.t. prod(x) >= 25, sum(x^2) = 40, 1 <= x <= 5."""

    def setup(self):
        self.add_input('x', np.ones(4))
        self.add_output('f')
        self.add_output('g1')
        self.add_output('g2')
        self.declare_partials('*', '*')

    def compute(self, inputs, outputs):
        x = inputs['x']
        outputs['f'] = x[0] * x[3] * (x[0] + x[1] + x[2]) + x[2]
        outputs['g1'] = np.prod(x)
        outputs['g2'] = np.sum(x ** 2)

    def compute_partials(self, inputs, J):
        x = inputs['x']
        s = x[0] + x[1] + x[2]
        J['f', 'x'] = [x[3] * s + x[0] * x[3], x[0] * x[3], x[0] * x[3] + 1.0, x[0] * s]
        J['g1', 'x'] = [np.prod(np.delete(x, k)) for k in range(4)]
        J['g2', 'x'] = 2.0 * x


def hs71_problem(name, driver=None, scaled=False):
    p = om.Problem(name=name, reports=False)
    p.model.add_subsystem('c', HS71(), promotes=['*'])
    if scaled:
        # driver scaling on every kind of variable: the optimum must not move
        p.model.add_design_var('x', lower=1.0, upper=5.0, ref0=0.5, ref=6.0)
        p.model.add_objective('f', ref=20.0, ref0=1.0)
        p.model.add_constraint('g1', lower=25.0, ref=100.0)
        p.model.add_constraint('g2', equals=40.0, scaler=0.1, adder=3.0)
    else:
        p.model.add_design_var('x', lower=1.0, upper=5.0)
        p.model.add_objective('f')
        p.model.add_constraint('g1', lower=25.0)
        p.model.add_constraint('g2', equals=40.0)
    p.driver = driver if driver is not None else IpoptDriver(print_results=False)
    p.setup()
    p.set_val('x', [1.0, 5.0, 5.0, 1.0])
    return p


@pytest.mark.parametrize('scaled', [False, True])
def test_hs71_optimum(scaled):
    p = hs71_problem(f'hs71_{scaled}', scaled=scaled)
    p.driver.opt_settings['tol'] = 1e-9
    result = p.run_driver()
    assert result.success
    assert p.driver.ipopt_status == 0
    assert 'success' in p.driver.ipopt_message.lower()
    assert p.driver.ipopt_iterations > 0
    assert_near_equal(p.get_val('f')[0], HS71_F, 1e-7)
    assert_near_equal(p.get_val('x'), HS71_X, 1e-6)
    assert p.get_val('g1')[0] >= 25.0 - 1e-6
    assert_near_equal(p.get_val('g2')[0], 40.0, 1e-8)


def test_warm_start_multipliers_resolve_from_the_optimum_with_its_multipliers():
    """A re-solve that starts from the previous optimum (what the EIF loop does after a surrogate update):
    with the previous run's multipliers (warm_start_multipliers) IPOPT's iteration 0 is that KKT point
    (primal and dual infeasibility at the first run's tolerance, the bound pushes 1e-9); from the point alone
    the default bound push (1e-2) moves it off the optimum. Either way the re-solve ends at the optimum; the
    first run (no multipliers yet) is an ordinary cold start. Iteration 0 is the start IPOPT builds, not a
    point of the iterative path, so this holds on any machine (how many iterations the rest takes does not)."""
    start = {}
    for warm in (False, True):
        p = hs71_problem(f'hs71_warm_{warm}')
        p.driver.options['warm_start_multipliers'] = warm
        p.driver.opt_settings.update(tol=1e-9, mu_init=1e-6)
        p.run_driver()
        assert p.driver.warm_started is False and p.driver.ipopt_status == 0
        p.run_driver()                                  # from the optimum the first run left
        assert p.driver.warm_started is warm and p.driver.ipopt_status == 0
        assert_near_equal(p.get_val('f')[0], HS71_F, 1e-7)
        it0, obj0, inf_pr0, inf_du0, _ = p.driver.ipopt_history[0]
        assert it0 == 0
        start[warm] = (obj0, inf_pr0, inf_du0)
    assert start[True][0] == pytest.approx(HS71_F, rel=1e-7)
    assert start[True][1] < 1e-6 and start[True][2] < 1e-6, start
    assert start[False][1] > 1e-3, start


def test_hs71_caching_one_model_run_per_point():
    """IPOPT's separate f/g/grad/jac callbacks must not rerun the model at the same point."""
    p = hs71_problem('hs71_cache')
    counts = {'compute': 0}
    comp = p.model.c
    orig = comp.compute

    def counted(inputs, outputs):
        counts['compute'] += 1
        orig(inputs, outputs)

    comp.compute = counted
    p.run_driver()
    drv = p.driver
    # each model run is a distinct design point (plus the initial and, at most, the final run)
    assert counts['compute'] <= drv._n_obj_evals + 2
    # one total-derivative computation per Jacobian point, never more than model runs
    assert drv._n_jac_evals <= drv._n_obj_evals + 1
    assert drv.result.model_evals == counts['compute']


class Chain(om.ExplicitComponent):
    """f = sum((x - 1)^2) + 0.1 sum(x), c_i = x_i^2 - x_{i+1} (sparse constraint Jacobian)."""

    def initialize(self):
        self.options.declare('n', types=int, desc='number of variables')

    def setup(self):
        n = self.options['n']
        self.add_input('x', np.full(n, 2.0))
        self.add_output('f')
        self.add_output('c', np.zeros(n - 1))
        self.declare_partials('f', 'x')
        ar = np.arange(n - 1)
        self.declare_partials('c', 'x', rows=np.r_[ar, ar], cols=np.r_[ar, ar + 1])

    def compute(self, inputs, outputs):
        x = inputs['x']
        outputs['f'] = np.sum((x - 1.0) ** 2)
        outputs['c'] = x[:-1] ** 2 - x[1:]

    def compute_partials(self, inputs, J):
        x = inputs['x']
        J['f', 'x'] = 2.0 * (x - 1.0)
        J['c', 'x'] = np.r_[2.0 * x[:-1], -np.ones(x.size - 1)]


def test_jacobian_structure_is_sparse_and_unique():
    """Structure from coloring: only true nonzeros, no duplicate (row, col) pairs."""
    n = 30
    p = om.Problem(name='chain_struct', reports=False)
    p.model.add_subsystem('c', Chain(n=n), promotes=['*'])
    p.model.add_design_var('x', lower=0.0, upper=5.0)
    p.model.add_objective('f')
    p.model.add_constraint('c', equals=0.0)
    p.driver = IpoptDriver(print_results=False)
    p.setup()
    p.run_driver()
    drv = p.driver
    rows, cols = drv.jacobianstructure()
    assert rows.dtype == np.int32 and cols.dtype == np.int32
    pairs = rows.astype(np.int64) * drv._n + cols
    assert np.unique(pairs).size == pairs.size
    # chain constraints c_i = x_i^2 - x_{i+1}: two nonzeros per row
    assert rows.size == 2 * (n - 1)
    assert p.driver.result.success
    assert_near_equal(p.get_val('x'), np.ones(n), 1e-5)


# ----------------------------------------------------------------------------------------------
# linear constraints
# ----------------------------------------------------------------------------------------------
class Quad(om.ExplicitComponent):
    def setup(self):
        self.add_input('x', np.zeros(3))
        self.add_output('f')
        self.add_output('lin', np.zeros(2))
        self.add_output('nl')
        self.declare_partials('f', 'x')
        self.declare_partials('lin', 'x', val=np.array([[1.0, 1.0, 1.0], [1.0, -1.0, 0.0]]))
        self.declare_partials('nl', 'x')
        self.lin_partials_calls = 0

    def compute(self, inputs, outputs):
        x = inputs['x']
        outputs['f'] = np.sum((x - np.array([1.0, 2.0, 4.0])) ** 2)
        outputs['lin'] = [x[0] + x[1] + x[2], x[0] - x[1]]
        outputs['nl'] = x[2] ** 2

    def compute_partials(self, inputs, J):
        x = inputs['x']
        J['f', 'x'] = 2.0 * (x - np.array([1.0, 2.0, 4.0]))
        J['nl', 'x'] = [0.0, 0.0, 2.0 * x[2]]


def test_linear_constraints():
    """min |x - (1,2,4)|^2 s.t. sum(x) = 3, x0 - x1 in [-0.5, 0.5] (linear), x2^2 <= 4."""
    p = om.Problem(name='lincons', reports=False)
    p.model.add_subsystem('c', Quad(), promotes=['*'])
    p.model.add_design_var('x', lower=-10.0, upper=10.0, ref=2.0)
    p.model.add_objective('f')
    p.model.add_constraint('lin', indices=[0], alias='sum', equals=3.0, linear=True)
    p.model.add_constraint('lin', indices=[1], alias='diff', lower=-0.5, upper=0.5,
                           linear=True, ref=0.5)
    p.model.add_constraint('nl', upper=4.0)
    p.driver = IpoptDriver(print_results=False)
    p.driver.opt_settings['tol'] = 1e-10
    p.setup()
    p.run_driver()
    assert p.driver.result.success
    # KKT by hand: x2 = 2 (nl active, multiplier 0.5), x0 + x1 = 1, x0 - x1 = -0.5 (active,
    # multiplier -0.5), sum multiplier 2 -> x = (0.25, 0.75, 2)
    assert_near_equal(p.get_val('x'), [0.25, 0.75, 2.0], 1e-6)
    # linear Jacobian computed once: the linear _TotalJacInfo exists and the IPOPT rows for
    # the linear constraints hold the constant coefficients (scaled: dv ref 2, diff ref 0.5)
    drv = p.driver
    assert drv._total_jac_linear is not None
    assert drv._m == 3 and drv._m_nl == 1
    A = np.zeros((drv._m, drv._n))
    A[drv._struct_rows, drv._struct_cols] = drv._jac_buffer
    assert_near_equal(A[1], [2.0, 2.0, 2.0], 1e-12)
    assert_near_equal(A[2], [4.0, -4.0, 0.0], 1e-12)


# ----------------------------------------------------------------------------------------------
# failures
# ----------------------------------------------------------------------------------------------
class Fragile(om.ExplicitComponent):
    """f = (x - 3)^2, raising AnalysisError for x > x_fail (IPOPT must back off, not crash)."""

    def initialize(self):
        self.options.declare('x_fail', default=3.5, desc='model fails above this x')

    def setup(self):
        self.add_input('x', 0.0)
        self.add_output('f')
        self.add_output('g')
        self.declare_partials('*', 'x')
        self.failures = 0

    def compute(self, inputs, outputs):
        x = inputs['x'][0]
        if x > self.options['x_fail']:
            self.failures += 1
            raise AnalysisError(f'x = {x} is outside the model range')
        outputs['f'] = (x - 3.0) ** 2
        outputs['g'] = x

    def compute_partials(self, inputs, J):
        J['f', 'x'] = 2.0 * (inputs['x'] - 3.0)
        J['g', 'x'] = 1.0


def fragile_problem(name, x_fail, x0):
    p = om.Problem(name=name, reports=False)
    p.model.add_subsystem('c', Fragile(x_fail=x_fail), promotes=['*'])
    p.model.add_design_var('x', lower=-100.0, upper=100.0)
    p.model.add_objective('f', ref=0.01)   # large first step: IPOPT overshoots into x > x_fail
    p.model.add_constraint('g', lower=-50.0)
    p.driver = IpoptDriver(print_results=False)
    p.setup()
    p.set_val('x', x0)
    return p


def test_analysis_error_is_a_failed_evaluation():
    p = fragile_problem('fragile', x_fail=3.2, x0=-20.0)
    result = p.run_driver()
    assert p.model.c.failures > 0, 'test did not exercise the failure path'
    assert result.success
    assert_near_equal(p.get_val('x')[0], 3.0, 1e-6)


def test_analysis_error_everywhere_fails_cleanly():
    p = fragile_problem('fragile_all', x_fail=-1e9, x0=0.0)
    result = p.run_driver()
    assert not result.success
    assert p.driver.fail
    assert p.driver.ipopt_status not in (0, 1)


def test_run_driver_reports_failure_on_iteration_limit():
    p = hs71_problem('hs71_maxiter')
    p.driver.opt_settings['max_iter'] = 2
    result = p.run_driver()
    assert result.success is False
    assert p.driver.ipopt_status == -1
    assert p.driver.result.exit_status == 'FAIL: Maximum_Iterations_Exceeded'
    assert 'iteration' in p.driver.ipopt_message.lower()


def test_infeasible_problem_reports_failure():
    p = om.Problem(name='infeasible', reports=False)
    p.model.add_subsystem('c', HS71(), promotes=['*'])
    p.model.add_design_var('x', lower=1.0, upper=2.0)
    p.model.add_objective('f')
    p.model.add_constraint('g2', equals=40.0)   # sum x^2 <= 16 < 40 in the box
    p.driver = IpoptDriver(print_results=False)
    p.setup()
    result = p.run_driver()
    assert not result.success
    assert p.driver.ipopt_status == 2


def test_python_exception_in_model_propagates():
    class Broken(om.ExplicitComponent):
        def setup(self):
            self.add_input('x', 1.0)
            self.add_output('f')
            self.declare_partials('f', 'x')

        def compute(self, inputs, outputs):
            if inputs['x'][0] != 1.0:
                raise ZeroDivisionError('boom')
            outputs['f'] = inputs['x'] ** 2

        def compute_partials(self, inputs, J):
            J['f', 'x'] = 2 * inputs['x']

    p = om.Problem(name='broken', reports=False)
    p.model.add_subsystem('c', Broken(), promotes=['*'])
    p.model.add_design_var('x', lower=-3.0, upper=3.0)
    p.model.add_objective('f')
    p.driver = IpoptDriver(print_results=False)
    p.setup()
    with pytest.raises(ZeroDivisionError):
        p.run_driver()


def test_bad_option_type_is_explained():
    p = hs71_problem('hs71_badopt')
    p.driver.opt_settings['tol'] = 0   # int for a float option: converted, then IPOPT's range applies
    with pytest.raises(ValueError, match=r"opt_settings\.tol = 0: expected a number > 0"):
        p.run_driver()


# ----------------------------------------------------------------------------------------------
# recording
# ----------------------------------------------------------------------------------------------
def test_recording_driver_cases():
    p = hs71_problem('hs71_rec')
    rec_file = 'hs71_cases.sql'
    p.driver.add_recorder(om.SqliteRecorder(rec_file))
    p.driver.recording_options['includes'] = ['*']
    p.setup()
    p.set_val('x', [1.0, 5.0, 5.0, 1.0])
    p.run_driver()
    p.cleanup()
    cr = om.CaseReader(p.get_outputs_dir() / rec_file)
    cases = cr.list_cases('driver', out_stream=None)
    assert len(cases) == p.driver.iter_count
    assert len(cases) >= p.driver.ipopt_iterations
    first = cr.get_case(cases[0])
    last = cr.get_case(cases[-1])
    assert_near_equal(first.get_design_vars()['x'], [1.0, 5.0, 5.0, 1.0], 1e-12)
    assert_near_equal(last.get_objectives()['f'][0], HS71_F, 1e-6)
    assert_near_equal(last.get_val('x'), p.get_val('x'), 1e-12)


# ----------------------------------------------------------------------------------------------
# make_driver
# ----------------------------------------------------------------------------------------------
def test_make_driver():
    drv = make_driver()
    assert isinstance(drv, IpoptDriver)
    drv = make_driver('ipopt', opt_settings={'max_iter': 7}, hessian='limited-memory')
    assert drv.opt_settings == {'max_iter': 7}
    slsqp = make_driver('slsqp', maxiter=50)
    assert isinstance(slsqp, om.ScipyOptimizeDriver)
    assert slsqp.options['optimizer'] == 'SLSQP' and slsqp.options['maxiter'] == 50
    with pytest.raises(ValueError, match='unknown driver'):
        make_driver('cobyla-ish')


def test_make_driver_pyoptsparse_missing():
    try:
        import pyoptsparse  # noqa: F401
        pytest.skip('pyoptsparse is installed')
    except ImportError:
        pass
    for name in ('pyoptsparse:SNOPT', 'pyoptsparse:IPOPT'):
        with pytest.raises(ImportError, match='pyoptsparse'):
            make_driver(name)


def test_make_driver_slsqp_solves_hs71():
    p = hs71_problem('hs71_slsqp', driver=make_driver('slsqp', disp=False, tol=1e-10))
    p.run_driver()
    assert_near_equal(p.get_val('f')[0], HS71_F, 1e-6)


def test_default_settings_are_typed():
    """Every default IPOPT option has the Python type IPOPT expects (checked by cyipopt)."""
    import cyipopt

    class Tiny:
        def objective(self, x):
            return float(x[0] ** 2)

        def gradient(self, x):
            return 2 * x

    nlp = cyipopt.Problem(n=1, m=0, problem_obj=Tiny(), lb=[-1.0], ub=[1.0])
    for key, val in DEFAULT_OPT_SETTINGS.items():
        nlp.add_option(key, val)
    nlp.close()


# ----------------------------------------------------------------------------------------------
# Dymos
# ----------------------------------------------------------------------------------------------
def test_dymos_brachistochrone():
    p = brachistochrone('brach_ipopt')
    result = p.run_driver()
    assert result.success
    assert_near_equal(p.get_val('traj.phase0.timeseries.time')[-1, 0], 1.8016, 1e-3)
    # the Jacobian handed to IPOPT is sparse
    rows, _ = p.driver.jacobianstructure()
    assert rows.size < 0.2 * p.driver._m * p.driver._n


def _perturbed_rerun(p):
    """Run the driver again from a perturbed optimum (the EIF loop's re-solve of one set-up problem)."""
    p.set_val('traj.phase0.t_duration', 1.05 * p.get_val('traj.phase0.t_duration'))
    p.run_driver()
    return p.driver


def test_rerun_reuses_the_coloring_and_structure_with_the_same_iterates():
    """A second run_driver of the same set-up problem reuses the first run's coloring and Jacobian
    structure (OpenMDAO would compute them again) and follows exactly the path it follows without it; a
    new setup computes them again."""
    runs = {}
    for reuse in (True, False):
        p = brachistochrone(f'brach_reuse_{reuse}', reuse_structure=reuse)
        p.run_driver()
        assert not p.driver.structure_reused
        first = p.driver._coloring_info.coloring
        totals = p.driver._sparse_totals
        drv = _perturbed_rerun(p)
        assert drv.structure_reused is reuse
        assert (drv._coloring_info.coloring is first) is reuse
        assert totals is not None and (drv._sparse_totals is totals) is reuse     # its SparseTotals too
        runs[reuse] = (drv.ipopt_iterations, np.array(drv.ipopt_info['x']),
                       tuple(np.asarray(a).copy() for a in drv.jacobianstructure()))
        if reuse:                       # a new setup (new variables): computed again
            phase = p.model.traj.phases.phase0
            p.setup()
            phase.set_time_val(initial=0.0, duration=2.0)
            for name, val in (('x', [0, 10]), ('y', [10, 5]), ('v', [0, 9.9])):
                phase.set_state_val(name, val)
            phase.set_control_val('theta', [5, 100.5])
            p.run_driver()
            assert not p.driver.structure_reused
            assert p.driver.result.success
    assert runs[True][0] == runs[False][0]
    np.testing.assert_array_equal(runs[True][1], runs[False][1])
    for a, b in zip(runs[True][2], runs[False][2]):
        np.testing.assert_array_equal(a, b)


def _structures_both_ways(drv, monkeypatch):
    """The Jacobian structure built from the coloring's nonzero list and from OpenMDAO's per-sub-Jacobian
    sparsity (the path before it), for the driver's installed coloring."""
    coloring = drv._coloring_info.coloring
    attrs = ('_jac_rows_dense', '_jac_cols', '_grad_idx', '_obj_sparsity_cols')
    assert drv._structure_from_nonzeros(coloring) is not None       # the direct path applies
    drv._build_jac_structure(coloring)
    direct = [np.asarray(getattr(drv, a)).copy() for a in attrs]
    with monkeypatch.context() as mp:
        mp.setattr(type(drv), '_structure_from_nonzeros', lambda self, c: None)
        drv._build_jac_structure(coloring)
    legacy = [np.asarray(getattr(drv, a)).copy() for a in attrs]
    return direct, legacy


@pytest.mark.parametrize('case', ['brachistochrone', 'ssto', 'seed', 'openmdao-coloring'])
def test_jacobian_structure_from_the_coloring_nonzeros_is_openmdaos(case, monkeypatch):
    """The structure mapped straight from the coloring's nonzeros equals the one from OpenMDAO's
    get_subjac_sparsity: forward coloring (brachistochrone), linear constraints beside the nonlinear ones
    (SSTO), the seed ascent's bidirectional coloring with its dense stability rows, OpenMDAO's own coloring."""
    from .problems import seed_at_start
    if case == 'brachistochrone':
        p = brachistochrone('brach_struct')
    elif case == 'openmdao-coloring':
        p = brachistochrone('brach_struct_om', coloring='openmdao')
    elif case == 'ssto':
        p = _bench().build_ssto(IpoptDriver(print_results=False), num_segments=4, name='ssto_struct')
    else:
        p = seed_at_start('seed_struct', num_segments=2)
    if case != 'seed':
        p.driver.opt_settings['max_iter'] = 0
        p.run_driver()
    direct, legacy = _structures_both_ways(p.driver, monkeypatch)
    for a, b in zip(direct, legacy):
        np.testing.assert_array_equal(a, b)
    assert direct[0].size > 0


def test_dymos_ssto():
    """Dymos SSTO example (has a linear boundary constraint), t_f about 143 s."""
    p = _bench().build_ssto(IpoptDriver(print_results=False), num_segments=8, name='ssto_ipopt')
    result = p.run_driver()
    assert result.success
    assert p.driver._lin_cons, 'example should exercise the linear-constraint path'
    # Dymos' published optimum t_f = 143 s (ssto/doc/test_doc_ssto_earth.py, 3 figures: +-0.35 %); 8 GL-3
    # segments stop short of the mesh limit by ~0.6 % (t_f 142.85, 143.31, 143.51 s on 8, 16, 32 segments)
    tf = p.get_val('traj.phase0.timeseries.time')[-1, 0]
    assert_near_equal(tf, 143.0, 1e-2)
    # constant mass flow F / (g0 Isp) from 117 t: the final mass follows from t_f exactly (ODE defaults)
    assert_near_equal(p.get_val('traj.phase0.timeseries.m')[-1, 0], 117000.0 - 2.1e6 / (9.80665 * 265.2) * tf, 1e-6)
    assert_near_equal(p.get_val('traj.phase0.timeseries.y')[-1, 0], 1.85e5, 1e-5)
    assert_near_equal(p.get_val('traj.phase0.timeseries.vx')[-1, 0], 7796.6961, 1e-5)


def test_fd_colored_hessian_hs71():
    """The optional exact-structure Hessian (colored FD of the Lagrangian gradient) converges."""
    p = hs71_problem('hs71_hess', driver=IpoptDriver(print_results=False, hessian='fd-colored'))
    p.driver.opt_settings['tol'] = 1e-8
    result = p.run_driver()
    assert result.success
    assert_near_equal(p.get_val('f')[0], HS71_F, 1e-6)
    hess = p.driver._hess
    rows, cols = hess.hessianstructure()
    assert np.all(rows >= cols)
    # compare with the analytic Hessian of the Lagrangian at a point
    x = np.array([1.2, 4.0, 3.5, 1.5])
    lam = np.array([0.3, -0.7])
    H = np.zeros((4, 4))
    H[rows, cols] = hess.hessian(x, lam, 2.0)
    s = x[0] + x[1] + x[2]
    Hf = np.array([[2 * x[3], x[3], x[3], 2 * x[0] + x[1] + x[2]],
                   [x[3], 0, 0, x[0]], [x[3], 0, 0, x[0]], [2 * x[0] + x[1] + x[2], x[0], x[0], 0]])
    Hg1 = np.array([[0 if i == j else np.prod(np.delete(x, [i, j])) for j in range(4)]
                    for i in range(4)])
    Hg2 = 2 * np.eye(4)
    expected = np.tril(2.0 * Hf + lam[0] * Hg1 + lam[1] * Hg2)
    assert s > 0
    assert_near_equal(H, expected, 1e-5)
