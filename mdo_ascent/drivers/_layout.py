"""The NLP that `ipopt.IpoptDriver` hands IPOPT: sizes, bounds and ordering of x and g, the sparse triplet
structure of the constraint Jacobian (from the total coloring), the linear constraints (Jacobian computed
once) and the `SparseTotals` fast path. `NLPLayout` is a mixin of the driver (its methods use the
driver's design variables, responses and vectors).
"""
import time

import numpy as np

from mdo_ascent.drivers._totals import NotApplicable, SparseTotals

#: bounds at or beyond this magnitude are infinite for IPOPT (its nlp_lower/upper_bound_inf default 1e19)
IPOPT_INF = 1e19


def _infinite_beyond_ipopt(lower, upper):
    """In place: -inf / inf for bounds beyond IPOPT's infinity (OpenMDAO's "no bound" sentinel is +-1e30)."""
    lower[lower <= -IPOPT_INF] = -np.inf
    upper[upper >= IPOPT_INF] = np.inf


class NLPLayout:
    """Mixin of `IpoptDriver`: the layout and Jacobian structure of the NLP."""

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
        _infinite_beyond_ipopt(self._xl, self._xu)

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
        _infinite_beyond_ipopt(self._gl, self._gu)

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
        direct = self._structure_from_nonzeros(coloring) if coloring is not None else None
        if coloring is not None and direct is None:
            sparsity = coloring.get_subjac_sparsity()

        if direct is not None:
            rows, cols = direct
            keep = rows != 0
            self._obj_sparsity_cols = np.unique(cols[~keep])
            rows = np.concatenate([np.zeros(n, dtype=int), rows[keep]])
            cols = np.concatenate([np.arange(n), cols[keep]])
        elif sparsity is None:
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

    def _structure_from_nonzeros(self, coloring):
        """(rows, cols) of the nonlinear responses' nonzeros in IPOPT's [grad f; dg_nl/dx] numbering, mapped
        straight from the coloring's nonzero list by one gather per axis; what ``get_subjac_sparsity`` (a
        small sparse matrix per sub-Jacobian, 0.25 s on the seed's 10 segments) gives, per
        tests/drivers/test_ipopt.py. None when the coloring does not name its rows and columns."""
        names = (coloring._row_vars, coloring._row_var_sizes, coloring._col_vars, coloring._col_var_sizes)
        if not all(names) or getattr(coloring, '_nzrows', None) is None:
            return None

        def index_map(var_names, sizes, targets):
            """Position of each coloring row (column) in IPOPT's numbering, -1 where it has none."""
            start = dict(zip(var_names, np.cumsum([0] + list(sizes[:-1]))))
            size = dict(zip(var_names, sizes))
            out = np.full(int(sum(sizes)), -1, dtype=np.int64)
            for keys, first, count in targets:
                key = next((k for k in keys if k in start), None)
                if key is None:
                    continue
                if size[key] != count:
                    return None
                out[start[key]:start[key] + count] = first + np.arange(count)
            return out
        row_targets = [((self._obj_name, self._responses.get(self._obj_name, {}).get('source')), 0, 1)]
        for name in self._nl_cons:
            sl = self._con_slices[name]
            row_targets.append(((name, self._responses.get(name, {}).get('source')), 1 + sl.start,
                                sl.stop - sl.start))
        col_targets = [((name, self._designvars[name]['source']), sl.start, sl.stop - sl.start)
                       for name, sl in self._dv_slices.items()]
        row_map = index_map(coloring._row_vars, coloring._row_var_sizes, row_targets)
        col_map = index_map(coloring._col_vars, coloring._col_var_sizes, col_targets)
        if row_map is None or col_map is None:
            return None
        rows = row_map[np.asarray(coloring._nzrows)]
        cols = col_map[np.asarray(coloring._nzcols)]
        keep = (rows >= 0) & (cols >= 0)
        return rows[keep], cols[keep]

    def _setup_sparse_totals(self, coloring):
        """Use `SparseTotals` (colored totals straight into the triplet values) where it applies. A run that
        reuses the previous run's coloring and structure (`IpoptDriver._reuse_structure`) reuses its
        `SparseTotals` too, with its captured seeds and batching decision (an EIF re-solve: ~25 ms less)."""
        kept = getattr(self, '_sparse_kept', None)
        if getattr(self, 'structure_reused', False) and kept is not None and kept[0] is coloring:
            self._sparse_totals = kept[1]
            return
        self._sparse_kept = None
        self._setup_new_sparse_totals(coloring)
        self._sparse_kept = (coloring, self._sparse_totals)

    def _setup_new_sparse_totals(self, coloring):
        self._sparse_totals = None
        if not self.options['sparse_totals'] or coloring is None or not SparseTotals.applicable(self):
            return
        try:
            st = SparseTotals(self, self._nl_responses, self._dv_names)
        except NotApplicable:
            return
        if not self.options['batched_totals']:
            st.batched = False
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
