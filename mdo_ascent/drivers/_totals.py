"""Colored total derivatives straight into IPOPT's sparse triplet values, for `IpoptDriver`.

OpenMDAO's `_TotalJacInfo.compute_totals` (3.45) fills a dense total Jacobian: it zeroes it, writes
each color's derivatives column by column in a Python loop, then scales every entry (units, then driver
scaling) of the dense array, and the driver finally gathers the few nonzeros IPOPT wants. On Delta III
(10 segments, 1,664 x 1,594) those dense passes cost more than the 21 linear solves of the coloring.

`SparseTotals` keeps OpenMDAO's machinery for everything that matters (linearisation, seeds, linear
solves, the solution-to-Jacobian index maps, unit and driver scale factors) and only changes where the
numbers go: each color's solution is gathered with one precomputed fancy index into the vector of the
Jacobian's nonzeros, scaled by precomputed per-nonzero factors. It applies to a single-process forward
coloring (what `fast_total_coloring` produces); `SparseTotals.applicable` says when, and the driver
uses OpenMDAO's dense path otherwise.
"""
import numpy as np

from openmdao.core.total_jac import _TotalJacInfo

COLOR_KEY = '@simul_coloring'


class NotApplicable(Exception):
    """The total Jacobian is not a single-process forward coloring: use OpenMDAO's dense path."""


class SparseTotals:
    """
    Values of a colored total Jacobian at its structural nonzeros.

    Parameters
    ----------
    driver : Driver
        The driver (its total coloring installed).
    of, wrt : list of str
        Responses (rows) and design variables (columns), in the driver's order.
    """

    def __init__(self, driver, of, wrt):
        problem = driver._problem()
        self._model = problem.model
        self._tj = tj = _TotalJacInfo(problem, of, wrt, 'array', approx=False, driver_scaling=True)
        coloring = tj.simul_coloring
        if coloring is None or list(tj.modes) != ['fwd'] or list(tj.idx_iter_dict['fwd']) != [COLOR_KEY] \
                or tj.jac_scratch is not None:
            raise NotApplicable()
        n_rows, n_cols = tj.J.shape
        self.shape = (n_rows, n_cols)

        # the structural nonzeros, row-major, and the columns each color solves for
        self._colors = [(inds, setter, meta)
                        for inds, setter, _, meta in tj.idx_iter_dict['fwd'][COLOR_KEY][1](
                            tj.idx_iter_dict['fwd'][COLOR_KEY][0], 'fwd')]
        row_col_map = coloring.get_row_col_map('fwd')
        rows = np.concatenate([np.asarray(row_col_map[c], dtype=np.int64) for c in range(n_cols)])
        cols = np.concatenate([np.full(len(row_col_map[c]), c, dtype=np.int64) for c in range(n_cols)])
        flat = rows * n_cols + cols
        order = np.argsort(flat, kind='stable')
        self.flat = flat[order]                     # row * n_cols + col of each nonzero, sorted
        self.rows, self.cols = np.divmod(self.flat, n_cols)
        slot = np.empty_like(order)
        slot[order] = np.arange(order.size)         # position in self.flat of nonzero k of (rows, cols)

        deriv_idxs = tj.sol2jac_map['fwd'][0]
        col_start = np.concatenate([[0], np.cumsum([len(row_col_map[c]) for c in range(n_cols)])])
        self._gathers = []
        for inds, _, _ in self._colors:
            ks = np.concatenate([np.arange(col_start[c], col_start[c + 1]) for c in inds])
            self._gathers.append((np.asarray(deriv_idxs)[rows[ks]], slot[ks]))

        # unit and driver scale factors of each nonzero: scale a Jacobian of ones as OpenMDAO would
        tj.J[:] = 1.0
        tj._apply_unit_scaling(tj.J_dict)
        if tj.has_scaling:
            driver._autoscaler.apply_jac_scaling(tj.J_dict)
        self._factor = tj.J.reshape(-1)[self.flat].copy()
        self.values = np.zeros(self.flat.size)

    @staticmethod
    def applicable(driver):
        """Whether the driver's installed coloring and model allow the sparse path."""
        problem = driver._problem()
        model = problem.model
        coloring = driver._coloring_info.coloring
        return (coloring is not None and coloring._fwd is not None and coloring._rev is None
                and not getattr(coloring, '_subtractions', None)
                and model.comm.size == 1 and not model._owns_approx_jac
                and not driver.recording_options['record_derivatives']
                and 'totals' not in driver.options['debug_print'])

    def compute(self):
        """Linearise the model, solve every color, and return the scaled nonzero values (self.flat order)."""
        tj, model = self._tj, self._model
        model._problem_meta['ncompute_totals'] += 1
        model._dinputs.set_val(0.0)
        model._doutputs.set_val(0.0)
        model._dresiduals.set_val(0.0)
        model._tot_jac = tj
        vals = self.values
        with tj._totjac_context():
            relevance = tj.relevance
            ln_solver = model._linear_solver
            with relevance.active(ln_solver.use_relevance()):
                with relevance.all_seeds_active():
                    try:
                        with model._scaled_context_all():
                            model._linearize(sub_do_ln=ln_solver._linearize_children())
                        ln_solver._linearize()
                    finally:
                        model._tot_jac = None
                out_vec = tj.output_vec['fwd']
                for (inds, setter, meta), (src, dst) in zip(self._colors, self._gathers):
                    model._problem_meta['seed_vars'] = meta['seed_vars']
                    setter(inds, meta, 'fwd')
                    with relevance.seeds_active(fwd_seeds=meta['seed_vars'], rev_seeds=None):
                        with model._scaled_context_all():
                            model._solve_linear('fwd')
                    vals[dst] = out_vec.asarray()[src]
                    tj.nsolves += 1
                model._problem_meta['seed_vars'] = None
        vals *= self._factor
        return vals
