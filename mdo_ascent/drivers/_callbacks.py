"""Model evaluation, caching and the cyipopt callbacks of `ipopt.IpoptDriver` (mixin `IpoptCallbacks`).

Model runs and total derivatives are cached by design point, so IPOPT's separate objective, constraint,
gradient and Jacobian callbacks at one point run the model once and compute the totals once. A model that
fails to evaluate (an AnalysisError, a non-finite objective or constraint) is reported to IPOPT as an
evaluation error, which makes it cut the step; any other Python error stops IPOPT and is re-raised by
`IpoptDriver.run`.
"""
import sys
import time

import numpy as np
from openmdao.core.analysis_error import AnalysisError
from openmdao.core.driver import RecordingDebugging


class EvalFailed(Exception):
    """Raised internally when the model could not be evaluated at a point."""


class IpoptCallbacks:
    """Mixin of `IpoptDriver`: cached model runs and totals, and the callbacks cyipopt calls."""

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
        """Run the model at x unless it was already run there. Raise EvalFailed if it failed."""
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
            raise EvalFailed()
        if self._f is not None and not np.isfinite(self._f):
            raise EvalFailed()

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
            raise EvalFailed()
        self._x_jac = np.array(x, copy=True)
        self._n_jac_evals += 1
        self.timings['totals'] += time.perf_counter() - t0

    def _guard(self, func, x):
        """Call func(x), translating failures into what cyipopt expects."""
        try:
            return func(x)
        except EvalFailed:
            import cyipopt      # present: only IPOPT calls back
            raise cyipopt.CyIpoptEvaluationError() from None
        except BaseException:
            # kept here, so `intermediate` stops IPOPT and `run` raises it: cyipopt's Hessian callback swallows an
            # exception (a KeyboardInterrupt, the CLI's SIGTERM) without stopping IPOPT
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
                raise EvalFailed()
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
