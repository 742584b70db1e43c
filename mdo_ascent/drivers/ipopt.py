"""IPOPT driver for OpenMDAO through cyipopt, without pyoptsparse.

`IpoptDriver` is an `om.Driver` that also serves as the cyipopt problem object.  It hands IPOPT

* the design variables with their driver-scaled bounds (``ref``/``ref0``/``scaler``/``adder``),
* the nonlinear constraints (equality and one- or two-sided inequality) followed by the linear
  constraints, whose Jacobian is computed once and kept,
* the constraint Jacobian as a sparse triplet structure taken from OpenMDAO's total-derivative
  coloring (the same sparsity ``pyOptSparseDriver`` uses), never as a dense matrix,
* a limited-memory Hessian by default, or optionally an exact-structure Hessian of the Lagrangian
  built by colored finite differences of the Lagrangian gradient (``hessian='fd-colored'``).

Model evaluations and total derivatives are cached by design point, so IPOPT's separate objective,
constraint, gradient and Jacobian callbacks at one point run the model once and compute the
totals once.  Every IPOPT option can be set through ``driver.opt_settings``; the defaults are in
`DEFAULT_OPT_SETTINGS` (tuned for collocation NLPs, see docs/drivers.md).
"""
import sys
import time

import numpy as np
import openmdao.api as om
from openmdao.core.analysis_error import AnalysisError
from openmdao.core.driver import Driver, RecordingDebugging

from mdo_ascent.drivers._coloring import fast_total_coloring
from mdo_ascent.drivers._totals import NotApplicable, SparseTotals
from mdo_ascent.ipopt_options import check_ipopt_options

try:  # pragma: no cover - import guard
    import cyipopt
except ImportError:  # pragma: no cover
    cyipopt = None


#: IPOPT options applied unless the user sets them in ``driver.opt_settings``.
DEFAULT_OPT_SETTINGS = {
    'print_level': 0,
    'sb': 'yes',
    'max_iter': 3000,
    'tol': 1e-6,
    'constr_viol_tol': 1e-6,
    # The L-BFGS tail: the optimum is found long before the dual infeasibility reaches `tol`.
    # Stop ("Solved_To_Acceptable_Level") once, for 5 consecutive iterations, the constraints
    # are satisfied to 1e-6, the relative objective change is below 1e-7 and the overall error
    # is below 1e-2.  On the shuttle reentry (Radau 15x3) this cut 115 iterations to 71 with the
    # objective unchanged to 2e-9 (relative).
    'acceptable_tol': 1e-2,
    'acceptable_constr_viol_tol': 1e-6,
    'acceptable_obj_change_tol': 1e-7,
    'acceptable_iter': 5,
    'mu_strategy': 'adaptive',
    'bound_mult_init_method': 'mu-based',
    'nlp_scaling_method': 'gradient-based',
}

#: IPOPT options of a multiplier warm start (`warm_start_multipliers`); opt_settings override them. The
#: small pushes keep the previous optimum (and its active bounds) where it is.
WARM_START_SETTINGS = {
    'warm_start_init_point': 'yes',
    'warm_start_bound_push': 1e-9,
    'warm_start_bound_frac': 1e-9,
    'warm_start_slack_bound_push': 1e-9,
    'warm_start_slack_bound_frac': 1e-9,
    'warm_start_mult_bound_push': 1e-9,
}

#: IPOPT return statuses treated as success (Solve_Succeeded, Solved_To_Acceptable_Level).
SUCCESS_STATUSES = (0, 1)

#: Human-readable names of IPOPT's ApplicationReturnStatus codes.
STATUS_NAMES = {
    0: 'Solve_Succeeded',
    1: 'Solved_To_Acceptable_Level',
    2: 'Infeasible_Problem_Detected',
    3: 'Search_Direction_Becomes_Too_Small',
    4: 'Diverging_Iterates',
    5: 'User_Requested_Stop',
    6: 'Feasible_Point_Found',
    -1: 'Maximum_Iterations_Exceeded',
    -2: 'Restoration_Failed',
    -3: 'Error_In_Step_Computation',
    -4: 'Maximum_CpuTime_Exceeded',
    -5: 'Maximum_WallTime_Exceeded',
    -10: 'Not_Enough_Degrees_Of_Freedom',
    -11: 'Invalid_Problem_Definition',
    -12: 'Invalid_Option',
    -13: 'Invalid_Number_Detected',
    -100: 'Unrecoverable_Exception',
    -101: 'NonIpopt_Exception_Thrown',
    -102: 'Insufficient_Memory',
    -199: 'Internal_Error',
}

_HESSIAN_CHOICES = ('limited-memory', 'fd-colored')


class _EvalFailed(Exception):
    """Raised internally when the model could not be evaluated at a point."""


class IpoptDriver(Driver):
    """
    Driver that solves the problem with IPOPT through cyipopt.

    Parameters
    ----------
    **kwargs : dict
        Driver options (see `_declare_options`).

    Attributes
    ----------
    opt_settings : dict
        IPOPT options (any option IPOPT knows, with the right Python type: ``1e-6`` or ``0.0``
        for float options, ``int`` for integer options, ``str`` for string options).  They
        override `DEFAULT_OPT_SETTINGS`.
    fail : bool
        True if the last run did not end with an IPOPT success status.
    ipopt_status : int or None
        IPOPT's ApplicationReturnStatus of the last run.
    ipopt_message : str
        IPOPT's return message of the last run.
    ipopt_info : dict or None
        The info dictionary returned by cyipopt (x, g, obj_val, multipliers, status...).
    ipopt_iterations : int
        Number of IPOPT iterations of the last run.
    ipopt_history : list of tuple
        (iteration, scaled objective, primal infeasibility, dual infeasibility, mu) per
        IPOPT iteration of the last run.
    timings : dict
        Wall-clock seconds spent in: model evaluations, total derivatives, Hessian, IPOPT setup,
        and the whole solve.
    """

    def __init__(self, **kwargs):
        super().__init__(**kwargs)

        if cyipopt is None:  # pragma: no cover
            raise ImportError("IpoptDriver needs cyipopt: pip install cyipopt "
                              "(or the cyipopt-wheels package)")

        self.supports['optimization'] = True
        self.supports['inequality_constraints'] = True
        self.supports['equality_constraints'] = True
        self.supports['two_sided_constraints'] = True
        self.supports['linear_constraints'] = True
        self.supports['simultaneous_derivatives'] = True
        self.supports['total_jac_sparsity'] = True
        self.supports['gradients'] = True

        self.supports['multiple_objectives'] = False
        #: the last run's multipliers {'lagrange', 'zl', 'zu'} (option warm_start_multipliers), None before
        self.multipliers = None
        self.supports['active_set'] = False
        self.supports['integer_design_vars'] = False
        self.supports['distributed_design_vars'] = False
        self.supports['linear_only_designvars'] = False
        self.supports._read_only = True

        self.opt_settings = {}
        self.fail = False
        self.iter_count = 0
        self.ipopt_status = None
        self.ipopt_message = ''
        self.ipopt_info = None
        self.ipopt_iterations = 0
        self.ipopt_history = []
        self.timings = {}
        self._exc_info = None
        self._reset_state()

    def _declare_options(self):
        self.options.declare('hessian', default='limited-memory', values=_HESSIAN_CHOICES,
                             desc="'limited-memory' (IPOPT's L-BFGS) or 'fd-colored': exact "
                                  "Hessian of the Lagrangian by colored forward differences "
                                  "of the Lagrangian gradient (reverse-mode totals).")
        self.options.declare('hessian_fd_step', default=1e-7, lower=0.0,
                             desc="Relative finite-difference step (scaled space) for "
                                  "hessian='fd-colored'.")
        self.options.declare('auto_coloring', types=bool, default=True,
                             desc='Declare total-derivative coloring automatically if the user '
                                  'did not (needed for a sparse Jacobian).')
        self.options.declare('coloring', default='fast', values=('fast', 'openmdao'),
                             desc="How a dynamic total coloring (declared by the user or by "
                                  "auto_coloring) is computed: 'fast' (sparsity from "
                                  "sparsity_full_jacs Jacobians, vectorised greedy coloring) or "
                                  "'openmdao' (Problem.get_total_coloring).")
        self.options.declare('sparsity_full_jacs', types=int, default=1, lower=1,
                             desc="Number of full total Jacobians used for the sparsity with "
                                  "coloring='fast'.")
        self.options.declare('sparse_totals', types=bool, default=True,
                             desc="Compute a colored total Jacobian (forward, reverse or bidirectional) "
                                  "straight into IPOPT's sparse values (SparseTotals) instead of "
                                  "OpenMDAO's dense array (same numbers; False for the dense path).")
        self.options.declare('progress', default=None, allow_none=True,
                             desc="Callable(dict) called every progress_every IPOPT iterations with "
                                  "keys iteration, objective (scaled), infeasibility (primal), "
                                  "dual_infeasibility, mu.")
        self.options.declare('progress_every', types=int, default=10, lower=1,
                             desc="Iterations between two progress calls.")
        self.options.declare('warm_start_multipliers', types=bool, default=False,
                             desc="Start IPOPT from the previous run's constraint and bound multipliers "
                                  "(warm_start_init_point) when the NLP has the same sizes: for re-solves "
                                  "of one problem after a small change (EIF surrogate update, new wind).")
        self.options.declare('print_results', types=bool, default=True,
                             desc='Print a one-line summary of the IPOPT result.')

    def _get_name(self):
        return 'IpoptDriver'

    def get_exit_status(self):
        """
        Return 'SUCCESS: <IPOPT status name>' or 'FAIL: <IPOPT status name>'.

        Returns
        -------
        str
            Exit status of the last run (also stored in ``driver.result.exit_status``).
        """
        if self.ipopt_status is None:
            return 'NOT_RUN'
        name = STATUS_NAMES.get(self.ipopt_status, str(self.ipopt_status))
        return f"{'FAIL' if self.fail else 'SUCCESS'}: {name}"

    # ------------------------------------------------------------------------------------------
    # setup
    # ------------------------------------------------------------------------------------------
    def _setup_driver(self, problem):
        super()._setup_driver(problem)
        if len(self._objs) > 1:
            raise RuntimeError(f'{self.msginfo}: IpoptDriver does not support multiple '
                               'objectives.')
        if self.options['auto_coloring'] and self._get_static_coloring() is None \
                and not self._coloring_info.dynamic:
            self.declare_coloring(show_summary=False, min_improve_pct=0.0)

    def _reset_state(self):
        self._x_model = None       # design point at which the model was last run
        self._model_ok = False     # whether that run succeeded
        self._f = None
        self._g_nl = None
        self._x_jac = None         # design point of the cached totals
        self._jac_vals = None
        self._grad_f = None
        self._n_obj_evals = 0
        self._n_jac_evals = 0

    # ------------------------------------------------------------------------------------------
    # run
    # ------------------------------------------------------------------------------------------
    def run(self):
        """
        Run IPOPT on the problem.

        Returns
        -------
        bool
            Failure flag; True if IPOPT did not report success.
        """
        t_start = time.perf_counter()
        self.result.reset()
        problem = self._problem()
        model = problem.model
        self.iter_count = 0
        self.ipopt_iterations = 0
        self.ipopt_status = None
        self.ipopt_message = ''
        self.ipopt_info = None
        self.ipopt_history = []
        self.warm_started = False
        self._total_jac = None
        self._total_jac_linear = None
        self._sparse_totals = None
        self._exc_info = None
        self._reset_state()
        self.timings = {'model': 0.0, 'totals': 0.0, 'hessian': 0.0, 'coloring': 0.0,
                        'setup': 0.0, 'solve': 0.0}

        self._check_for_missing_objective()
        self._check_for_invalid_desvar_values()
        # IPOPT's own option list, before the model runs: a bad name or value fails now, in one line
        user_settings = check_ipopt_options(self.opt_settings, f"{self.msginfo}: opt_settings",
                                            driver_options=False)

        # Initial run: needed for coloring and for the linear-constraint intercepts.
        x0 = self._dv_array()
        with model._relevance.nonlinear_active('iter'):
            self._recorded_run(model)
        self._x_model = x0.copy()
        self._store_responses()

        self._build_layout(x0)

        # Total coloring (computes it if dynamic and not yet computed).
        t0 = time.perf_counter()
        info = self._coloring_info
        coloring = None
        if self.options['coloring'] == 'fast' and info.dynamic and info.static is None \
                and info.do_compute_coloring():
            coloring = fast_total_coloring(self, self.options['sparsity_full_jacs'])
        if coloring is None:
            coloring = problem.get_total_coloring(info, run_model=False)
        self.timings['coloring'] = time.perf_counter() - t0
        self._build_jac_structure(coloring)
        self._build_linear_constraints(x0)
        self._setup_sparse_totals(coloring)

        if self.options['hessian'] == 'fd-colored':
            from mdo_ascent.drivers._hessian import LagrangianHessian
            self._hess = LagrangianHessian(self)
        else:
            self._hess = None

        nlp = cyipopt.Problem(n=self._n, m=self._m, problem_obj=self,
                              lb=self._xl, ub=self._xu, cl=self._gl, cu=self._gu)
        settings = dict(DEFAULT_OPT_SETTINGS)
        if self._hess is None:
            settings['hessian_approximation'] = 'limited-memory'
        else:
            settings['hessian_approximation'] = 'exact'
        settings.update(user_settings)
        for key, val in settings.items():
            try:
                nlp.add_option(key, val)
            except TypeError as err:
                raise TypeError(f"{self.msginfo}: IPOPT refuses option {key!r}={val!r}: {err}") from None
        self.timings['setup'] = time.perf_counter() - t_start

        t_solve = time.perf_counter()
        warm = self._warm_multipliers(nlp)
        try:
            x_opt, info = nlp.solve(x0, **warm)
        finally:
            nlp.close()
        self.timings['solve'] = time.perf_counter() - t_solve
        if self._exc_info is not None:
            exc = self._exc_info
            self._exc_info = None
            raise exc[1].with_traceback(exc[2])

        self.ipopt_info = info
        self.multipliers = {'lagrange': np.array(info['mult_g']), 'zl': np.array(info['mult_x_L']),
                            'zu': np.array(info['mult_x_U'])}
        self.ipopt_status = int(info['status'])
        msg = info['status_msg']
        self.ipopt_message = msg.decode() if isinstance(msg, bytes) else str(msg)
        self.fail = self.ipopt_status not in SUCCESS_STATUSES

        # Leave the model at the solution and record it as the final driver case.
        if self._x_model is None or not np.array_equal(x_opt, self._x_model) \
                or not self._model_ok:
            self._set_dvs(x_opt)
            self._recorded_run(model)
            self._x_model = x_opt.copy()

        self.result.iter_count = self.ipopt_iterations
        self.timings['total'] = time.perf_counter() - t_start
        if self.options['print_results'] and problem.comm.rank == 0:
            print(f"IpoptDriver: {self.get_exit_status()} ({self.ipopt_message}) after "
                  f"{self.ipopt_iterations} iterations, objective {info['obj_val']:.10g} "
                  f"(scaled), {self.timings['total']:.2f} s")
        return self.fail

    def _warm_multipliers(self, nlp):
        """With option warm_start_multipliers: the previous run's multipliers (same NLP sizes) for
        nlp.solve and IPOPT's warm-start options; {} otherwise."""
        prev = self.multipliers
        if not self.options['warm_start_multipliers'] or prev is None \
                or prev['lagrange'].size != self._m or prev['zl'].size != self._n:
            return {}
        settings = dict(WARM_START_SETTINGS)
        settings.update({k: v for k, v in check_ipopt_options(self.opt_settings, f"{self.msginfo}: opt_settings",
                                                              driver_options=False).items()
                         if k in WARM_START_SETTINGS})
        for key, val in settings.items():
            nlp.add_option(key, val)
        self.warm_started = True
        return dict(prev)

    # ------------------------------------------------------------------------------------------
    # problem layout
    # ------------------------------------------------------------------------------------------
    def _dv_array(self):
        dv_vec = self._vectors['design_var']
        dv_vec.update_from_model(driver=self, driver_scaling=True)
        return np.array(dv_vec.asarray(), dtype=float)

    def _set_dvs(self, x):
        dv_vec = self._vectors['design_var']
        dv_vec.set_data(x, driver_scaling=True)
        self._set_design_vars(driver_scaling=True)

    def _build_layout(self, x0):
        """Sizes, bounds and the ordering of IPOPT's x and g."""
        self._dv_names = list(self._designvars)
        self._dv_slices = {}
        i = 0
        for name, meta in self._designvars.items():
            size = meta['global_size'] if meta['distributed'] else meta['size']
            self._dv_slices[name] = slice(i, i + size)
            i += size
        self._n = int(i)
        if self._n == 0:
            raise RuntimeError(f'{self.msginfo}: problem has no design variables.')
        if x0.size != self._n:  # pragma: no cover - sanity check
            raise RuntimeError('design variable vector size mismatch')

        dv_bounds = self._autoscaler.get_bounds_scaling('design_var')
        self._xl = np.empty(self._n)
        self._xu = np.empty(self._n)
        for name, sl in self._dv_slices.items():
            lower, upper = dv_bounds[name].lower, dv_bounds[name].upper
            self._xl[sl] = -np.inf if lower is None else lower
            self._xu[sl] = np.inf if upper is None else upper
        # OpenMDAO's "no bound" sentinel is +-1e30: IPOPT's infinity is >= 1e19.
        self._xl[self._xl <= -1e19] = -np.inf
        self._xu[self._xu >= 1e19] = np.inf

        self._obj_name = next(iter(self._objs))
        self._nl_cons = [n for n, m in self._cons.items() if not m['linear']]
        self._lin_cons = [n for n, m in self._cons.items() if m['linear']]
        self._nl_responses = [self._obj_name] + self._nl_cons

        con_bounds = self._autoscaler.get_bounds_scaling('constraint')
        lows, ups = [], []
        self._con_slices = {}
        j = 0
        for name in self._nl_cons + self._lin_cons:
            meta = self._cons[name]
            size = meta['global_size'] if meta['distributed'] else meta['size']
            self._con_slices[name] = slice(j, j + size)
            j += size
            b = con_bounds[name]
            if meta['equals'] is not None:
                lo = up = np.broadcast_to(np.asarray(b.equals, dtype=float), (size,))
            else:
                lo = np.full(size, -np.inf) if b.lower is None else \
                    np.broadcast_to(np.asarray(b.lower, dtype=float), (size,))
                up = np.full(size, np.inf) if b.upper is None else \
                    np.broadcast_to(np.asarray(b.upper, dtype=float), (size,))
            lows.append(lo)
            ups.append(up)
        self._m = int(j)
        self._m_nl = sum(self._con_slices[n].stop - self._con_slices[n].start
                         for n in self._nl_cons)
        self._gl = np.concatenate(lows) if lows else np.zeros(0)
        self._gu = np.concatenate(ups) if ups else np.zeros(0)
        self._gl[self._gl <= -1e19] = -np.inf
        self._gu[self._gu >= 1e19] = np.inf

    def _build_jac_structure(self, coloring):
        """
        Triplet structure of [grad f; dg_nl/dx] from the total coloring's sparsity.

        The rows/cols are stored once as int32 arrays: the row index of each nonzero in the dense
        total Jacobian OpenMDAO computes (objective rows first) is kept for a single fancy-index
        gather per Jacobian call.
        """
        n = self._n
        obj_size = self._objs[self._obj_name]['size']
        self._obj_size = obj_size
        if obj_size != 1:
            raise RuntimeError(f'{self.msginfo}: objective must be a scalar, '
                               f'{self._obj_name!r} has size {obj_size}.')
        n_rows = 1 + self._m_nl

        sparsity = None
        if coloring is not None:
            sparsity = coloring.get_subjac_sparsity()

        if sparsity is None:
            # No coloring: dense structure (fine only for small problems).
            rows, cols = np.divmod(np.arange(n_rows * n), n)
            self._obj_sparsity_cols = np.arange(n)
        else:
            row_off = {self._obj_name: 0}
            for name in self._nl_cons:
                row_off[name] = 1 + self._con_slices[name].start
            rs, cs = [], []
            for of in self._nl_responses:
                src = self._responses[of]['source'] if of in self._responses else of
                subs = sparsity.get(of, sparsity.get(src))
                if subs is None:
                    continue
                for wrt, sl in self._dv_slices.items():
                    wsrc = self._designvars[wrt]['source']
                    sub = subs.get(wrt, subs.get(wsrc))
                    if sub is None:
                        continue
                    r, c, _ = sub
                    rs.append(np.asarray(r) + row_off[of])
                    cs.append(np.asarray(c) + sl.start)
            rows = np.concatenate(rs) if rs else np.zeros(0, dtype=int)
            cols = np.concatenate(cs) if cs else np.zeros(0, dtype=int)
            # the objective gradient is always handed over dense; its sparsity is kept for the
            # Hessian of the Lagrangian
            keep = rows != 0
            self._obj_sparsity_cols = np.unique(cols[~keep])
            rows = np.concatenate([np.zeros(n, dtype=int), rows[keep]])
            cols = np.concatenate([np.arange(n), cols[keep]])

        # one entry per (row, col): IPOPT would add duplicates together
        flat = np.unique(rows.astype(np.int64) * n + cols)
        rows, cols = np.divmod(flat, n)
        is_obj = rows == 0
        self._grad_idx = cols[is_obj]                  # columns of grad f (all of them)
        con = ~is_obj
        self._jac_rows_dense = rows[con]               # row in OpenMDAO's dense totals
        self._jac_cols = cols[con]
        self._jac_flat = (self._jac_rows_dense * n + self._jac_cols)
        self._jac_nnz_nl = self._jac_cols.size

    def _setup_sparse_totals(self, coloring):
        """Use `SparseTotals` (colored totals straight into the triplet values) where it applies."""
        self._sparse_totals = None
        if not self.options['sparse_totals'] or coloring is None or not SparseTotals.applicable(self):
            return
        try:
            st = SparseTotals(self, self._nl_responses, self._dv_names)
        except NotApplicable:
            return
        if st.flat.size == 0:
            return
        pos = np.minimum(np.searchsorted(st.flat, self._jac_flat), st.flat.size - 1)
        if st.shape != (1 + self._m_nl, self._n) or not np.array_equal(st.flat[pos], self._jac_flat):
            return                      # not the structure IPOPT was given: keep the dense path
        obj = np.flatnonzero(st.rows == 0)
        self._sparse_totals = (st, pos, st.cols[obj], obj)

    def _build_linear_constraints(self, x0):
        """Linear-constraint Jacobian (computed once) and intercepts, in COO form."""
        if not self._lin_cons:
            self._lin_rows = np.zeros(0, dtype=np.int64)
            self._lin_cols = np.zeros(0, dtype=np.int64)
            self._lin_vals = np.zeros(0)
            self._lin_A = None
            self._lin_b = np.zeros(0)
        else:
            t0 = time.perf_counter()
            J = self._compute_totals(of=self._lin_cons, wrt=self._dv_names,
                                     return_format='array')
            self.timings['totals'] += time.perf_counter() - t0
            J = np.array(J, dtype=float)
            rr, cc = np.nonzero(J)
            from scipy.sparse import csr_matrix
            self._lin_A = csr_matrix((J[rr, cc], (rr, cc)), shape=J.shape)
            self._lin_rows = rr.astype(np.int64) + self._m_nl
            self._lin_cols = cc.astype(np.int64)
            self._lin_vals = J[rr, cc]
            con_vec = self._vectors['constraint']
            con_vec.update_from_model(driver=self, driver_scaling=True)
            g_lin0 = np.concatenate([np.atleast_1d(con_vec[n]) for n in self._lin_cons])
            self._lin_b = g_lin0 - self._lin_A @ x0

        self._struct_rows = np.concatenate([self._jac_rows_dense - 1,
                                            self._lin_rows]).astype(np.int32)
        self._struct_cols = np.concatenate([self._jac_cols, self._lin_cols]).astype(np.int32)
        self._jac_buffer = np.empty(self._struct_rows.size)
        self._jac_buffer[self._jac_nnz_nl:] = self._lin_vals

    # ------------------------------------------------------------------------------------------
    # model evaluation and caching
    # ------------------------------------------------------------------------------------------
    def _store_responses(self):
        if not self._model_ok:
            self._f = None
            self._g_nl = None
            return
        obj_vec = self._vectors['objective']
        obj_vec.update_from_model(driver=self, driver_scaling=True)
        self._f = float(obj_vec.asarray()[0])
        con_vec = self._vectors['constraint']
        con_vec.update_from_model(driver=self, driver_scaling=True)
        if self._cons:
            self._g_nl = np.concatenate([np.atleast_1d(con_vec[n]) for n in self._cons
                                         if not self._cons[n]['linear']] or [np.zeros(0)])
        else:
            self._g_nl = np.zeros(0)

    def _ensure_model(self, x, record=True):
        """Run the model at x unless it was already run there. Raise _EvalFailed if it failed."""
        if self._x_model is None or not np.array_equal(x, self._x_model):
            model = self._problem().model
            t0 = time.perf_counter()
            self._set_dvs(x)
            self._x_jac = None
            if record:
                self._recorded_run(model)
            else:   # Hessian finite-difference points are not driver iterations
                self._try_run(model)
            self._x_model = np.array(x, copy=True)
            self._n_obj_evals += 1
            self._store_responses()
            self.timings['model'] += time.perf_counter() - t0
        if not self._model_ok:
            raise _EvalFailed()
        if self._f is not None and not np.isfinite(self._f):
            raise _EvalFailed()

    def _try_run(self, model):
        try:
            self._run_solve_nonlinear()
            self._model_ok = True
        except AnalysisError:
            model._clear_iprint()
            self._model_ok = False

    def _recorded_run(self, model):
        """One model run recorded as a driver iteration (a failed evaluation is recorded too)."""
        with RecordingDebugging(self._get_name(), self.iter_count, self) as rec:
            self._try_run(model)
            rec.abs = 0.0
            rec.rel = 0.0
        self.iter_count += 1

    def _ensure_totals(self, x, record=True):
        self._ensure_model(x, record)
        if self._x_jac is not None and np.array_equal(x, self._x_jac):
            return
        t0 = time.perf_counter()
        try:
            if self._sparse_totals is not None:
                st, pos, obj_cols, obj = self._sparse_totals
                vals = st.compute()
                self._grad_f = np.zeros(self._n)
                self._grad_f[obj_cols] = vals[obj]
                if self._jac_nnz_nl:
                    np.take(vals, pos, out=self._jac_buffer[:self._jac_nnz_nl])
            else:
                J = self._compute_totals(of=self._nl_responses, wrt=self._dv_names,
                                         return_format='array')
                flat = J.reshape(-1)
                self._grad_f = np.array(J[0], dtype=float)
                if self._jac_nnz_nl:
                    np.take(flat, self._jac_flat, out=self._jac_buffer[:self._jac_nnz_nl])
        except AnalysisError:
            self._problem().model._clear_iprint()
            raise _EvalFailed()
        self._x_jac = np.array(x, copy=True)
        self._n_jac_evals += 1
        self.timings['totals'] += time.perf_counter() - t0

    def _guard(self, func, x):
        """Call func(x), translating failures into what cyipopt expects."""
        try:
            return func(x)
        except _EvalFailed:
            raise cyipopt.CyIpoptEvaluationError() from None
        except Exception:
            if self._exc_info is None:
                self._exc_info = sys.exc_info()
            raise

    # ------------------------------------------------------------------------------------------
    # cyipopt callbacks
    # ------------------------------------------------------------------------------------------
    def objective(self, x):
        """IPOPT callback: scaled objective at x."""
        def _f(x):
            self._ensure_model(x)
            return self._f
        return self._guard(_f, x)

    def gradient(self, x):
        """IPOPT callback: gradient of the scaled objective at x."""
        def _g(x):
            self._ensure_totals(x)
            return self._grad_f
        return self._guard(_g, x)

    def constraints(self, x):
        """IPOPT callback: scaled constraints at x (nonlinear, then linear)."""
        def _c(x):
            self._ensure_model(x)
            g = self._g_nl
            if not np.all(np.isfinite(g)):
                raise _EvalFailed()
            if self._lin_A is not None:
                g = np.concatenate([g, self._lin_A @ x + self._lin_b])
            return g
        return self._guard(_c, x)

    def jacobianstructure(self):
        """IPOPT callback: (rows, cols) of the constraint Jacobian nonzeros."""
        return self._struct_rows, self._struct_cols

    def jacobian(self, x):
        """IPOPT callback: values of the constraint Jacobian nonzeros."""
        def _j(x):
            self._ensure_totals(x)
            return self._jac_buffer
        return self._guard(_j, x)

    def intermediate(self, alg_mod, iter_count, obj_value, inf_pr, inf_du, mu, d_norm,
                     regularization_size, alpha_du, alpha_pr, ls_trials):
        """IPOPT callback at every iteration: count iterations; stop after a Python error."""
        self.ipopt_iterations = iter_count
        self.ipopt_history.append((iter_count, obj_value, inf_pr, inf_du, mu))
        report = self.options['progress']
        if report is not None and iter_count % self.options['progress_every'] == 0:
            report({'iteration': iter_count, 'objective': obj_value, 'infeasibility': inf_pr,
                    'dual_infeasibility': inf_du, 'mu': mu})
        return self._exc_info is None

    # Hessian callbacks only exist when hessian='fd-colored' (cyipopt looks them up with getattr
    # when the Problem is created), see __getattr__ below.
    def __getattr__(self, name):
        if name in ('hessian', 'hessianstructure'):
            hess = self.__dict__.get('_hess')
            if hess is not None:
                return getattr(hess, name)
        raise AttributeError(name)


def make_driver(name='ipopt', **options):
    """
    Make an OpenMDAO driver by name.

    Parameters
    ----------
    name : str
        ``'ipopt'`` (default: `IpoptDriver`), ``'slsqp'`` (``om.ScipyOptimizeDriver`` with SLSQP),
        or ``'pyoptsparse:<OPTIMIZER>'`` (e.g. ``'pyoptsparse:SNOPT'``, ``'pyoptsparse:IPOPT'``),
        which needs pyoptsparse installed.
    **options
        Driver options.  ``opt_settings=dict(...)`` is put in the driver's ``opt_settings``;
        ``declare_coloring=True/False`` (default True) controls total-derivative coloring;
        everything else goes to the driver's options.

    Returns
    -------
    om.Driver
        The driver.
    """
    opt_settings = options.pop('opt_settings', None) or {}
    coloring = options.pop('declare_coloring', True)
    key = name.strip()
    low = key.lower()
    if low == 'ipopt':
        driver = IpoptDriver(**options)
    elif low == 'slsqp':
        options.setdefault('optimizer', 'SLSQP')
        driver = om.ScipyOptimizeDriver(**options)
    elif low.startswith('pyoptsparse:'):
        optimizer = key.split(':', 1)[1].strip().upper()
        try:
            import pyoptsparse  # noqa: F401
        except ImportError:
            raise ImportError(f"make_driver({name!r}) needs pyoptsparse, which is not installed. "
                              "Install it (e.g. `conda install -c conda-forge pyoptsparse`; "
                              "SNOPT additionally needs the licensed SNOPT source built into "
                              "pyoptsparse), or use make_driver('ipopt').") from None
        driver = om.pyOptSparseDriver(optimizer=optimizer, **options)
    else:
        raise ValueError(f"make_driver: unknown driver name {name!r}; use 'ipopt', 'slsqp', "
                         "'pyoptsparse:SNOPT' or 'pyoptsparse:IPOPT'.")
    driver.opt_settings.update(opt_settings)
    if coloring and not isinstance(driver, IpoptDriver):
        driver.declare_coloring()
    elif coloring is False and isinstance(driver, IpoptDriver):
        driver.options['auto_coloring'] = False
    return driver
