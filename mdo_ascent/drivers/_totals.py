"""Colored total derivatives straight into IPOPT's sparse triplet values, for `IpoptDriver`.

OpenMDAO's `_TotalJacInfo.compute_totals` (3.45) fills a dense total Jacobian: it zeroes it, writes
each color's derivatives column by column in a Python loop, then scales every entry (units, then driver
scaling) of the dense array, and the driver finally gathers the few nonzeros IPOPT wants. On Delta III
(10 segments, 1,664 x 1,594) those dense passes cost more than the 21 linear solves of the coloring.

`SparseTotals` keeps OpenMDAO's machinery for everything that matters (linearisation, seeds, linear
solves, the solution-to-Jacobian index maps, unit and driver scale factors) and only changes where the
numbers go: each color's solution is gathered with one precomputed fancy index into the vector of the
Jacobian's nonzeros, scaled by precomputed per-nonzero factors. It applies to a single-process direct
coloring, forward, reverse or bidirectional (`fast_total_coloring`'s, or OpenMDAO's bidirectional one that
the trajectory uses with the stability criterion's dense rows); `SparseTotals.applicable` says when, and
the driver uses OpenMDAO's dense path otherwise.

The seeds of a coloring do not change between Jacobians, so after the first one (OpenMDAO's per-color solves,
its seeds captured) every color of a mode is solved in one `linear.TriangularSolve.solve_many` where the model's
solver offers it and the first Jacobian came out the same that way (driver option ``batched_totals``).
"""
import contextlib

import numpy as np

from openmdao.core.total_jac import _TotalJacInfo

COLOR_KEY = '@simul_coloring'


class NotApplicable(Exception):
    """The total Jacobian is not a single-process direct coloring: use OpenMDAO's dense path."""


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
        if coloring is None or tj.jac_scratch is not None \
                or any(list(tj.idx_iter_dict[mode]) != [COLOR_KEY] for mode in tj.modes):
            raise NotApplicable()
        n_rows, n_cols = tj.J.shape
        self.shape = (n_rows, n_cols)

        # every linear solve of the coloring (forward: a group of columns, reverse: a group of rows) and the
        # (row, col) of the nonzeros it yields, read from the solution vector at `src`
        self._solves = []
        rows, cols = [], []
        for mode in tj.modes:
            imeta, color_iter = tj.idx_iter_dict[mode][COLOR_KEY]
            row_col_map = coloring.get_row_col_map(mode)
            deriv_idxs = np.asarray(tj.sol2jac_map[mode][0])
            for inds, setter, _, meta in color_iter(imeta, mode):
                other = np.concatenate([np.asarray(row_col_map[i], dtype=np.int64) for i in inds])
                mine = np.concatenate([np.full(len(row_col_map[i]), i, dtype=np.int64) for i in inds])
                r, c = (other, mine) if mode == 'fwd' else (mine, other)
                self._solves.append((mode, inds, setter, meta, deriv_idxs[other]))
                rows.append(r)
                cols.append(c)
        count = [r.size for r in rows]
        flat = np.concatenate(rows) * n_cols + np.concatenate(cols)
        order = np.argsort(flat, kind='stable')
        self.flat = flat[order]                     # row * n_cols + col of each nonzero, sorted
        if np.any(np.diff(self.flat) == 0):         # an entry from two solves: not a direct coloring
            raise NotApplicable()
        self.rows, self.cols = np.divmod(self.flat, n_cols)
        slot = np.empty_like(order)
        slot[order] = np.arange(order.size)         # position in self.flat of the k-th nonzero found
        bounds = np.concatenate([[0], np.cumsum(count)])
        self._solves = [(*sv, slot[bounds[k]:bounds[k + 1]]) for k, sv in enumerate(self._solves)]

        # unit and driver scale factors of each nonzero: scale a Jacobian of ones as OpenMDAO would
        tj.J[:] = 1.0
        tj._apply_unit_scaling(tj.J_dict)
        if tj.has_scaling:
            driver._autoscaler.apply_jac_scaling(tj.J_dict)
        self._factor = tj.J.reshape(-1)[self.flat].copy()
        self.values = np.zeros(self.flat.size)
        self.batched = None         # undecided: the first compute checks the batched solves (`_decide_batching`)
        self._batch = None

    @staticmethod
    def applicable(driver):
        """Whether the driver's installed coloring and model allow the sparse path."""
        problem = driver._problem()
        model = problem.model
        coloring = driver._coloring_info.coloring
        return (coloring is not None and not getattr(coloring, '_subtractions', None)
                and model.comm.size == 1 and not model._owns_approx_jac
                and not driver.recording_options['record_derivatives']
                and 'totals' not in driver.options['debug_print'])

    def compute(self):
        """Linearise the model, solve every color, and return the scaled nonzero values (self.flat order)."""
        tj, model = self._tj, self._model
        vals = self.values
        with linearized(tj, model) as lu:
            if self.batched and hasattr(lu, 'solve_many'):
                self._solve_batched(lu, vals)
            else:
                seeds = self._solve_colors(vals, capture=self.batched is None)
                if self.batched is None:
                    self._decide_batching(model._linear_solver, lu, seeds, vals)
            model._problem_meta['seed_vars'] = None
        vals *= self._factor
        return vals

    def _solve_colors(self, vals, capture=False):
        """OpenMDAO's way: one seed and one linear solve per color; with ``capture``, the seeds (per mode, the
        right-hand sides as columns)."""
        tj, model = self._tj, self._model
        relevance = tj.relevance
        seeds = {mode: [] for mode in tj.modes}
        for mode, inds, setter, meta, src, dst in self._solves:
            model._problem_meta['seed_vars'] = meta['seed_vars']
            setter(inds, meta, mode)
            if capture:
                seeds[mode].append(tj.input_vec[mode].asarray().copy())
            fwd = mode == 'fwd'
            with relevance.seeds_active(fwd_seeds=meta['seed_vars'] if fwd else None,
                                        rev_seeds=None if fwd else meta['seed_vars']):
                with model._scaled_context_all():
                    model._solve_linear(mode)
            vals[dst] = tj.output_vec[mode].asarray()[src]
            tj.nsolves += 1
        return seeds

    def _decide_batching(self, ln_solver, lu, seeds, vals):
        """After the first per-color compute: use `_solve_batched` from now on if the model's linear solver
        solves its assembled matrix directly with a `solve_many` (`linear.TriangularSolve`), without scaling
        or cached right-hand sides in the way, and the batched solves give these very values (to 1e-12 of
        the largest)."""
        model = self._model
        self.batched = False
        if not (hasattr(lu, 'solve_many') and getattr(ln_solver, '_lin_rhs_checker', None) is None
                and not model._has_output_scaling and not model._has_resid_scaling
                and model._get_assembled_jac() is not None):
            return
        batch = {}
        for mode in seeds:
            mine = [(sv[4], sv[5]) for sv in self._solves if sv[0] == mode]        # (src, dst) per color
            if not mine:
                continue
            batch[mode] = (np.column_stack(seeds[mode]), np.concatenate([src for src, _ in mine]),
                           np.concatenate([np.full(src.size, j) for j, (src, _) in enumerate(mine)]),
                           np.concatenate([dst for _, dst in mine]))
        self._batch = batch
        check = np.zeros_like(vals)
        self._solve_batched(lu, check)
        self.batched = _same(check, vals)
        if self.batched:
            vals[:] = check             # the batched numbers from the first Jacobian on: one arithmetic per run

    def _solve_batched(self, lu, vals):
        """Every color of a mode in one `solve_many` of the seeds captured by the first compute (the seeds of
        a coloring do not change): the same linear solves as `_solve_colors`, without a Python pass through
        OpenMDAO's vectors per color (docs/drivers.md, "Batched total derivatives")."""
        for mode, (rhs, src, col, dst) in self._batch.items():
            x = lu.solve_many(rhs, 'N' if mode == 'fwd' else 'T')
            vals[dst] = x[src, col]
            self._tj.nsolves += rhs.shape[1]


@contextlib.contextmanager
def linearized(tj, model):
    """The model linearised for the total Jacobian `tj` inside the contexts `_TotalJacInfo.compute_totals` solves
    in (the computation counted, the derivative vectors cleared, the total-Jacobian context, the linear
    solver's relevance); yields the linear solver's factorisation (``_lu``, None if it keeps none)."""
    model._problem_meta['ncompute_totals'] += 1
    model._dinputs.set_val(0.0)
    model._doutputs.set_val(0.0)
    model._dresiduals.set_val(0.0)
    model._tot_jac = tj
    with tj._totjac_context():
        ln_solver = model._linear_solver
        with tj.relevance.active(ln_solver.use_relevance()):
            _linearize(tj, model)
            yield getattr(ln_solver, '_lu', None)


def _linearize(tj, model):
    """Linearise `model` for the total Jacobian `tj` as `_TotalJacInfo.compute_totals` does (under its
    context and relevance), its linear solver too."""
    ln_solver = model._linear_solver
    with tj.relevance.all_seeds_active():
        try:
            with model._scaled_context_all():
                model._linearize(sub_do_ln=ln_solver._linearize_children())
            ln_solver._linearize()
        finally:
            model._tot_jac = None


def _same(a, b, rtol=1e-12):
    """Whether a equals b to rtol of b's largest entry."""
    return bool(np.max(np.abs(a - b), initial=0.0) <= rtol * np.max(np.abs(b), initial=0.0))
