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

This module holds the driver's run (set-up, solve, result) and `make_driver`; its parts live beside it:
`_options` (IPOPT settings, status names, the driver's options), `_layout` (bounds, ordering and Jacobian
structure of the NLP), `_callbacks` (cached model evaluations and the cyipopt callbacks), `_coloring`,
`_totals` and `_hessian`. The names of `_options` are importable from here as before.
"""
import time

import numpy as np
import openmdao.api as om
from openmdao.core.driver import Driver

from mdo_ascent.drivers._callbacks import IpoptCallbacks
from mdo_ascent.drivers._coloring import fast_total_coloring
from mdo_ascent.drivers._layout import NLPLayout
from mdo_ascent.drivers._options import (COLLOCATION_SETTINGS, DEFAULT_OPT_SETTINGS, STATUS_NAMES, SUCCESS_STATUSES,
                                         WARM_START_SETTINGS, declare_driver_options)
from mdo_ascent.ipopt_options import check_ipopt_options

try:  # pragma: no cover - import guard
    import cyipopt
except ImportError:  # pragma: no cover
    cyipopt = None


class IpoptDriver(IpoptCallbacks, NLPLayout, Driver):
    """
    Driver that solves the problem with IPOPT through cyipopt.

    Parameters
    ----------
    **kwargs : dict
        Driver options (see `_options.declare_driver_options`).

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
        #: (key, coloring, Jacobian structure) of the last run (`_reuse_structure`)
        self._structure_cache = None
        #: whether the last run reused the previous run's coloring and structure
        self.structure_reused = False
        #: the Hessian the last run used ('limited-memory', 'collocation', 'fd-colored'), and with 'auto' why
        #: it is not 'collocation' (None if it is)
        self.hessian_used = None
        self.hessian_note = None
        self._collocation_kept = None      # the last run's CollocationHessian, for a re-solve of the problem
        self._reset_state()

    def _declare_options(self):
        declare_driver_options(self.options)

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
        self._start_run()
        problem = self._problem()
        self._check_for_missing_objective()
        self._check_for_invalid_desvar_values()
        # IPOPT's own option list, before the model runs: a bad name or value fails now, in one line
        user_settings = check_ipopt_options(self.opt_settings, f"{self.msginfo}: opt_settings",
                                            driver_options=False)
        x0 = self._prepare_nlp(problem)
        nlp = self._make_nlp(user_settings)
        self.timings['setup'] = time.perf_counter() - t_start

        t_solve = time.perf_counter()
        warm = self._warm_multipliers(nlp, user_settings)
        try:
            x_opt, info = nlp.solve(x0, **warm)
        finally:
            nlp.close()
        self.timings['solve'] = time.perf_counter() - t_solve
        if self._exc_info is not None:
            exc = self._exc_info
            self._exc_info = None
            raise exc[1].with_traceback(exc[2])

        self._store_result(info, x_opt, problem.model)
        self.result.iter_count = self.ipopt_iterations
        self.timings['total'] = time.perf_counter() - t_start
        if self.options['print_results'] and problem.comm.rank == 0:
            print(f"IpoptDriver: {self.get_exit_status()} ({self.ipopt_message}) after "
                  f"{self.ipopt_iterations} iterations, objective {info['obj_val']:.10g} "
                  f"(scaled), {self.timings['total']:.2f} s")
        return self.fail

    def _start_run(self):
        """Forget the previous run's results and caches (its multipliers stay, for a warm start)."""
        self.result.reset()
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

    def _prepare_nlp(self, problem):
        """Initial model run, NLP layout, total coloring, Jacobian structure, linear constraints and
        Hessian; returns the initial design point x0 (scaled)."""
        model = problem.model
        # Initial run: needed for coloring and for the linear-constraint intercepts.
        x0 = self._dv_array()
        with model._relevance.nonlinear_active('iter'):
            self._recorded_run(model)
        self._x_model = x0.copy()
        self._store_responses()

        self._build_layout(x0)

        # Total coloring (computes it if dynamic and not yet computed) and the Jacobian structure, or both
        # from the previous run of this set-up problem (`_reuse_structure`).
        t0 = time.perf_counter()
        info = self._coloring_info
        coloring = self._reuse_structure(problem)
        if coloring is None:
            if self.options['coloring'] == 'fast' and info.dynamic and info.static is None \
                    and info.do_compute_coloring():
                coloring = fast_total_coloring(self, self.options['sparsity_full_jacs'])
            if coloring is None:
                coloring = problem.get_total_coloring(info, run_model=False)
            self._build_jac_structure(coloring)
            self._keep_structure(problem, coloring)
        self.timings['coloring'] = time.perf_counter() - t0
        self._build_linear_constraints(x0)
        self._setup_sparse_totals(coloring)

        self._hess = self._make_hessian(problem)
        return x0

    def _make_hessian(self, problem):
        """The Hessian callbacks of option ``hessian`` (None: IPOPT's L-BFGS); sets ``hessian_used`` and, where
        'auto' fell back to L-BFGS, ``hessian_note`` (why). A collocation Hessian of the previous run is kept
        when the structure was reused (`_reuse_structure`: the same set-up problem, variables and responses)."""
        choice = self.options['hessian']
        self.hessian_note = None
        self.hessian_used = 'limited-memory'
        if choice == 'fd-colored':
            from mdo_ascent.drivers._hessian import LagrangianHessian
            self.hessian_used = choice
            return LagrangianHessian(self)
        if choice not in ('collocation', 'auto'):
            return None
        from mdo_ascent.drivers._collocation_hessian import CollocationHessian, NotApplicable
        kept = self._collocation_kept
        if kept is not None and self.structure_reused and kept.model is problem.model:
            hess = kept
        else:
            try:
                hess = CollocationHessian(self)
            except NotApplicable as err:
                self._collocation_kept = None
                if choice == 'collocation':
                    raise ValueError(f"{self.msginfo}: hessian='collocation' does not apply to this model: "
                                     f"{err}") from None
                self.hessian_note = str(err)
                return None
        self._collocation_kept = hess
        self.hessian_used = 'collocation'
        return hess

    #: what `_build_jac_structure` computes: kept with the coloring for the next run of the same problem
    _STRUCTURE_ATTRS = ('_obj_size', '_obj_sparsity_cols', '_grad_idx', '_jac_rows_dense', '_jac_cols',
                        '_jac_flat', '_jac_nnz_nl')

    def _structure_key(self, problem):
        """What the total Jacobian's structure depends on: the model's set-up (its variable metadata,
        replaced by every ``setup``), the design variables, responses and coloring settings."""
        info = self._coloring_info
        return (problem.model, problem.model._var_allprocs_abs2meta,
                tuple((n, m['size']) for n, m in self._designvars.items()),
                tuple((n, m['size'], bool(m.get('linear'))) for n, m in self._responses.items()),
                self.options['coloring'], self.options['sparsity_full_jacs'], info.tol, info.orders)

    def _reuse_structure(self, problem):
        """The coloring of this driver's previous run, installed again with its Jacobian structure, when the
        problem was not set up again since and has the same design variables and responses (option
        ``reuse_structure``); None otherwise.

        OpenMDAO forgets a dynamic coloring at every ``final_setup``, i.e. at every ``run_driver``, and so
        would compute it again: for the EIF loop's re-solves of one problem (only the surrogate's values
        change) that was a full sparsity Jacobian and the coloring per re-solve. The sparsity is
        structural (random sub-Jacobians), so it is the same."""
        cached, self.structure_reused = self._structure_cache, False
        info = self._coloring_info
        if (cached is None or not self.options['reuse_structure'] or not info.dynamic
                or info.static is not None):
            return None
        key = self._structure_key(problem)
        old = cached[0]
        if old[0] is not key[0] or old[1] is not key[1] or old[2:] != key[2:]:     # identity, then values
            return None
        coloring, structure = cached[1], cached[2]
        info.coloring = coloring
        self._setup_tot_jac_sparsity(coloring)
        for name, val in structure.items():
            setattr(self, name, val)
        self.structure_reused = True
        return coloring

    def _keep_structure(self, problem, coloring):
        """Keep a dynamic coloring and the structure built from it for `_reuse_structure`."""
        info = self._coloring_info
        if coloring is None or not info.dynamic or info.static is not None:
            self._structure_cache = None
            return
        self._structure_cache = (self._structure_key(problem), coloring,
                                 {name: getattr(self, name) for name in self._STRUCTURE_ATTRS})

    def _make_nlp(self, user_settings):
        """The cyipopt Problem with `DEFAULT_OPT_SETTINGS` overridden by the user's (checked) settings."""
        nlp = cyipopt.Problem(n=self._n, m=self._m, problem_obj=self,
                              lb=self._xl, ub=self._xu, cl=self._gl, cu=self._gu)
        settings = dict(DEFAULT_OPT_SETTINGS)
        if self._hess is None:
            settings['hessian_approximation'] = 'limited-memory'
        else:
            settings['hessian_approximation'] = 'exact'
        if self.hessian_used == 'collocation':
            settings.update(COLLOCATION_SETTINGS)
        settings.update(user_settings)
        for key, val in settings.items():
            try:
                nlp.add_option(key, val)
            except TypeError as err:
                raise TypeError(f"{self.msginfo}: IPOPT refuses option {key!r}={val!r}: {err}") from None
        return nlp

    def _store_result(self, info, x_opt, model):
        """IPOPT's status, message and multipliers; the model is left at (and records) the solution."""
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

    def _warm_multipliers(self, nlp, user_settings):
        """With option warm_start_multipliers: the previous run's multipliers (same NLP sizes) for
        nlp.solve and IPOPT's warm-start options (`WARM_START_SETTINGS`, overridden by the user's);
        {} otherwise."""
        prev = self.multipliers
        if not self.options['warm_start_multipliers'] or prev is None \
                or prev['lagrange'].size != self._m or prev['zl'].size != self._n:
            return {}
        settings = dict(WARM_START_SETTINGS)
        settings.update({k: v for k, v in user_settings.items() if k in WARM_START_SETTINGS})
        for key, val in settings.items():
            nlp.add_option(key, val)
        self.warm_started = True
        return dict(prev)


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
