"""Colored finite-difference Hessian of the Lagrangian for `IpoptDriver` (``hessian='fd-colored'``).

IPOPT's Lagrangian (in the driver-scaled space) is ``L = sigma f(x) + lambda^T g(x)``.  Its gradient
``sigma grad f + J^T lambda`` comes from the colored total Jacobian.  The Hessian's sparsity is
bounded by the functions' dependencies: ``H_ij`` can be nonzero only if some response depends on
both ``x_i`` and ``x_j``, so pattern(H) = B^T B with B the Jacobian pattern of [f; g_nonlinear]
(linear constraints add nothing).  Columns of H that share no row of that pattern get one color;
one forward difference of the Lagrangian gradient per color recovers every entry of those columns,
and the two estimates of each off-diagonal entry are averaged.

Cost per Hessian: one model run and one colored total Jacobian per color.
"""
import time

import numpy as np
from scipy.sparse import coo_matrix, csc_matrix

from mdo_ascent.drivers._coloring import greedy_column_groups


class LagrangianHessian:
    """
    Hessian callbacks (``hessianstructure``, ``hessian``) for cyipopt.

    Parameters
    ----------
    driver : IpoptDriver
        The driver, after its Jacobian structure was built.
    """

    def __init__(self, driver):
        self._drv = driver
        n = driver._n
        rows = np.concatenate([np.zeros(driver._obj_sparsity_cols.size, dtype=np.int64),
                               driver._jac_rows_dense])
        cols = np.concatenate([driver._obj_sparsity_cols, driver._jac_cols])
        B = csc_matrix((np.ones(rows.size), (rows, cols)), shape=(1 + driver._m_nl, n))
        P = (B.T @ B).tocsc()
        P.data[:] = 1.0
        P.sort_indices()
        self._pattern = P
        # Dense rows/columns (e.g. a phase duration that enters every defect) would make every
        # column conflict with every other one.  Give each dense column its own color and
        # recover its row by symmetry, so the other columns only need to be orthogonal on the
        # remaining rows.
        degree = np.diff(P.indptr)
        dense = degree > max(20, 4 * int(np.median(degree)))
        self._dense = dense
        sparse_cols = np.nonzero(~dense)[0]
        Ps = P[~dense][:, sparse_cols]
        self._groups = [[int(c)] for c in np.nonzero(dense)[0]] + \
            [sparse_cols[g].tolist() for g in greedy_column_groups(Ps)]
        lower = coo_matrix(P)
        keep = lower.row >= lower.col
        self._hrows = lower.row[keep].astype(np.int32)
        self._hcols = lower.col[keep].astype(np.int32)
        self.n_colors = len(self._groups)
        # per group: (columns, positions in P.data, their rows, their columns)
        data_col = np.repeat(np.arange(n), np.diff(P.indptr))
        self._scatter = []
        valid = np.zeros(P.nnz, dtype=bool)
        for grp in self._groups:
            grp = np.asarray(grp)
            pos = np.concatenate([np.arange(P.indptr[c], P.indptr[c + 1]) for c in grp])
            if len(grp) > 1:   # rows in dense rows are sums over the group: not usable
                pos = pos[~dense[P.indices[pos]]]
            valid[pos] = True
            self._scatter.append((grp, pos, P.indices[pos], data_col[pos]))
        # positions of (r, c) and (c, r) in P.data for every lower-triangle entry
        keys = data_col.astype(np.int64) * n + P.indices
        self._pos_rc = np.searchsorted(keys, self._hcols.astype(np.int64) * n + self._hrows)
        self._pos_cr = np.searchsorted(keys, self._hrows.astype(np.int64) * n + self._hcols)
        both = valid[self._pos_rc] & valid[self._pos_cr]
        self._w_rc = np.where(both, 0.5, valid[self._pos_rc].astype(float))
        self._w_cr = np.where(both, 0.5, valid[self._pos_cr].astype(float))
        if not np.all(valid[self._pos_rc] | valid[self._pos_cr]):  # pragma: no cover
            raise RuntimeError('Hessian coloring does not recover every entry')

    def hessianstructure(self):
        """Lower-triangular (rows, cols) of the Hessian of the Lagrangian."""
        return self._hrows, self._hcols

    def _grad_lagrangian(self, x, lam_nl, obj_factor, record):
        drv = self._drv
        drv._ensure_totals(x, record=record)
        g = obj_factor * drv._grad_f
        if drv._jac_nnz_nl:
            vals = drv._jac_buffer[:drv._jac_nnz_nl] * lam_nl[drv._jac_rows_dense - 1]
            g = g + np.bincount(drv._jac_cols, weights=vals, minlength=drv._n)
        return g

    def hessian(self, x, lagrange, obj_factor):
        """Values of the lower triangle of the Hessian of the Lagrangian at x."""
        drv = self._drv

        def _h(x):
            t0 = time.perf_counter()
            lam_nl = np.asarray(lagrange)[:drv._m_nl]
            g0 = self._grad_lagrangian(x, lam_nl, obj_factor, record=True)
            step = drv.options['hessian_fd_step']
            H = np.zeros(self._pattern.nnz)
            n = drv._n
            for grp, pos, rws, cls in self._scatter:
                h = step * np.maximum(1.0, np.abs(x[grp]))
                # step away from an upper bound, so the model is evaluated inside the box
                up = x[grp] + h > drv._xu[grp]
                h[up] = -h[up]
                xp = x.copy()
                xp[grp] += h
                g1 = self._grad_lagrangian(xp, lam_nl, obj_factor, record=False)
                hc = np.zeros(n)
                hc[grp] = h
                H[pos] = (g1[rws] - g0[rws]) / hc[cls]
            out = self._w_rc * H[self._pos_rc] + self._w_cr * H[self._pos_cr]
            drv.timings['hessian'] += time.perf_counter() - t0
            return out

        return drv._guard(_h, x)
