"""A DirectSolver whose sparse LU exploits the feed-forward structure of the trajectory models.

The models built by `mdo_ascent.trajectory` and `mdo_ascent.reentry` are explicit components only (Dymos
phases without solve_segments, the ODE disciplines, the orbit and sizing comps): every residual is
``o - f(i)``, the assembled matrix has -1 on its diagonal and its graph is acyclic. OpenMDAO's
`DirectSolver` factors it with SuperLU's defaults (COLAMD column order, partial pivoting with threshold 1),
which pivots away from that diagonal and fills the factors. Keeping the natural (OpenMDAO vector) order and
the diagonal pivots is exact for such a matrix and much cheaper; measured on Delta III (5 segments, a
9,926 x 9,926 system): factorisation 3.0 ms instead of 11.3 ms, one solve 0.18 ms instead of 0.42 ms.

Better still, an acyclic graph has a topological order: the unknowns permuted into it make the matrix lower
triangular, and a triangular matrix needs no factorisation at all. The solver finds that order once per matrix
structure (`TriangularSolve.of`: Kahn's algorithm on the sparsity, a whole level of independent unknowns at a
time) and then, per linearisation, only gathers the matrix's values into the permuted lower-triangular order; each
solve is one forward (or, transposed, backward) substitution by SuperLU's own triangular solve (SciPy's
`spsolve_triangular` kernel, without its per-call copies). Many right-hand sides at once (`solve_many`, the
batched total derivatives of `_totals.SparseTotals`) go level by level: one sparse block per level times all
the solved columns.
Seed physics, 10 segments (a 12,016-unknown system): 5.4 ms of natural-order LU per linearisation saved, the
solutions equal to round-off (tests/drivers/test_linear.py). A structure with a cycle keeps the natural LU.

Implicit components and solver loops break that structure. SuperLU still pivots off an exactly zero
diagonal (tests/drivers/test_linear.py: a KKT-like component), but a tiny diagonal pivot can make the
factors inaccurate: every factorisation is therefore checked (componentwise backward error of a random
right-hand side below `residual_tol`), and if it fails, or SuperLU reports a singular matrix, the solver
falls back to OpenMDAO's own factorisation (counted in `fallbacks`), so it is never less robust than
`om.DirectSolver`.

The assembly: OpenMDAO's `CSCMatrix` adds each of the ~900 sub-Jacobians of Delta III into the matrix with its
own index lookups and fancy-indexed ``+=`` (`_update_from_submat`, 125,568 calls in one solve). With option
``scatter_assembly`` (default True) the solver gives its model's assembled Jacobian a `ScatterAssembly`: the
sub-Jacobian values are copied into one buffer in COO order and put into the CSC values by one precomputed
scatter (a ``bincount`` where two sub-Jacobians share an entry). Same numbers; OpenMDAO's update is kept for
complex step and for the random sub-Jacobians of a sparsity computation.
"""
import numpy as np
import openmdao.api as om
import scipy.sparse.linalg
from scipy.sparse import csc_matrix, csr_matrix


#: the default of FeedForwardDirectSolver's option ``triangular`` (a benchmark switches it off to compare)
TRIANGULAR = True


class FeedForwardDirectSolver(om.DirectSolver):
    """`om.DirectSolver` (assembled sparse Jacobian) solving an acyclic matrix by substitution in a topological
    order (`TriangularSolve`), else by a natural-order, diagonal-pivot sparse LU."""

    def _declare_options(self):
        super()._declare_options()
        self.options.declare('residual_tol', default=1e-10, lower=0.0,
                             desc='relative residual |A x - b| / |b| of a random right-hand side above which the '
                                  'natural-order factors are rejected for OpenMDAO\'s partial-pivoting LU')
        self.options.declare('scatter_assembly', types=bool, default=True,
                             desc='assemble the CSC matrix by one precomputed scatter (ScatterAssembly) instead of '
                                  'one update per sub-Jacobian')
        self.options.declare('triangular', types=bool, default=TRIANGULAR,
                             desc='solve by substitution in a topological order of the unknowns when the matrix '
                                  'is acyclic (TriangularSolve: no factorisation), else factor it')
        self.options['assemble_jac'] = True

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.fallbacks = 0          # how many factorisations fell back to OpenMDAO's LU
        self._triangular_plans = {}  # TriangularSolve plans by matrix structure

    def _linearize(self):
        system = self._system()
        jac = system._get_assembled_jac()
        if self.options['scatter_assembly'] and jac is not None and not isinstance(
                jac.__dict__.get('_update_matrix'), ScatterAssembly):
            ScatterAssembly.install(jac)
        matrix = system._assembled_jac.get_dr_do_matrix() if system._get_assembled_jac() is not None else None
        if isinstance(matrix, csc_matrix) and system.comm.size == 1:
            lu = None
            if self.options['triangular']:
                lu = TriangularSolve.of(matrix, self._triangular_plans)
                if lu is not None and not _backward_stable(matrix, lu, self.options['residual_tol']):
                    lu = None
            if lu is None:
                lu = _natural_lu(matrix, self.options['residual_tol'])
            if lu is not None:
                self._lu = lu
                if self._lin_rhs_checker is not None:
                    self._lin_rhs_checker.clear()
                return
            self.fallbacks += 1
        super()._linearize()


def _natural_lu(matrix, residual_tol):
    """SuperLU factors of `matrix` in its natural order with diagonal pivots, or None if unusable."""
    try:
        lu = scipy.sparse.linalg.splu(matrix, permc_spec='NATURAL', diag_pivot_thresh=0.0)
    except RuntimeError:            # a zero pivot: not a feed-forward matrix
        return None
    return lu if _backward_stable(matrix, lu, residual_tol) else None


def _backward_stable(matrix, lu, residual_tol):
    """Whether ``lu.solve`` of a random right-hand side has a componentwise backward error below residual_tol."""
    b = np.random.default_rng(0).uniform(1.0, 2.0, matrix.shape[0])
    x = lu.solve(b)
    if not np.all(np.isfinite(x)):
        return False
    return not np.max(np.abs(matrix @ x - b)) > residual_tol * np.max(abs(matrix) @ np.abs(x) + b)


class TriangularSolve:
    """Solves with a square CSC matrix whose graph is acyclic, by substitution in a topological order.

    ``P A P^T`` (P: the order) is lower triangular; its columns scaled by the inverse diagonal make it unit
    lower triangular, which SuperLU's triangular solve takes as the factor L with U = I (what SciPy's
    `spsolve_triangular` passes it). ``solve(b, trans)`` has the interface of SciPy's `SuperLU.solve` ('N':
    A x = b, 'T': A^T x = b), which OpenMDAO's DirectSolver calls.
    """

    def __init__(self, plan, data):
        self._plan = plan
        order, inv, gather, diag_pos, cols, indices, indptr, self._level_cache = plan
        diag = data[diag_pos]
        self._invd = 1.0 / diag
        self._data = data[gather] * self._invd[cols]
        self._zero_ptr = np.zeros(indptr.size, dtype=np.intc)          # U = I: no stored entries
        self._values = data.copy()          # for the level blocks of `solve_many`, made when first asked for
        self._blocks = None

    @staticmethod
    def plan_of(matrix):
        """(order, inverse order, gather of the permuted values, positions of the diagonal, column of each
        permuted value, permuted indices, indptr) for `matrix`'s structure, or None if its graph has a cycle
        or a structurally zero diagonal."""
        n = matrix.shape[0]
        coo = matrix.tocoo()
        pos = np.arange(coo.nnz)
        off = coo.row != coo.col
        if np.count_nonzero(~off) != n or np.unique(coo.row[~off]).size != n:
            return None
        level = _levels(coo.row[off], coo.col[off], n)
        if level is None:
            return None                                   # a cycle: no topological order
        order = np.argsort(level, kind="stable")          # by level: a topological order
        inv = np.empty(n, dtype=np.int64)
        inv[order] = np.arange(n)
        perm = csc_matrix((pos + 1.0, (inv[coo.row], inv[coo.col])), shape=(n, n))
        perm.sort_indices()
        if perm.nnz != coo.nnz:
            return None                                   # duplicate entries: not a canonical matrix
        gather = perm.data.astype(np.int64) - 1
        cols = np.repeat(np.arange(n), np.diff(perm.indptr))
        if np.any(perm.indices < cols):
            return None
        diag_pos = np.empty(n, dtype=np.int64)
        diag_pos[coo.row[~off]] = pos[~off]
        return (order, inv, gather, diag_pos[order], cols, perm.indices.astype(np.intc), perm.indptr.astype(np.intc),
                {"coo": (coo.row[off], coo.col[off], pos[off], diag_pos), "level": level, "lorder": order,
                 "linv": inv})

    @classmethod
    def of(cls, matrix, plans):
        """A `TriangularSolve` of `matrix` (its plan cached in ``plans`` by structure), or None."""
        if _gstrs is None:
            return None
        key = (id(matrix.indptr), id(matrix.indices), matrix.nnz)
        entry = plans.get(key)
        if entry is None or entry[0] is not matrix.indptr or entry[1] is not matrix.indices:
            entry = plans[key] = (matrix.indptr, matrix.indices, cls.plan_of(matrix))
        plan = entry[2]
        if plan is None or np.any(matrix.data[plan[3]] == 0.0):
            return None
        return cls(plan, matrix.data)

    def solve(self, b, trans='N'):
        order, inv, _, _, _, indices, indptr, _ = self._plan
        n = order.size
        b = np.asarray(b, dtype=float)
        rhs = b[order] if trans == 'N' else b[order] * (self._invd if b.ndim == 1 else self._invd[:, None])
        x, info = _gstrs(trans, n, self._data.size, self._data, indices, indptr, n, 0, _EMPTY_F, _EMPTY_I,
                         self._zero_ptr, rhs)
        if info:
            raise RuntimeError('TriangularSolve: singular matrix')
        if trans == 'N':
            x = x * (self._invd if x.ndim == 1 else self._invd[:, None])
        return x[inv]

    def solve_many(self, b, trans='N'):
        """``solve`` of the columns of ``b`` (n x k) at once, level by level (`level_plan`): each level's
        unknowns depend only on earlier levels' (on later ones, transposed), so a level is one sparse
        matrix times the k solved columns. The same solutions as ``solve`` to round-off, in a fraction of k
        single solves (docs/drivers.md, "Batched total derivatives")."""
        lorder, linv, invd, _, _ = self._level_blocks()
        x = np.asarray(b, dtype=float)[lorder] * invd[:, None]
        self._substitute(x, trans)
        return x[linv]

    def solve_seeds(self, pos, val, rows, trans='N', chunk=128):
        """``solve(b, trans)[rows]`` for the k right-hand sides ``b_j = val_j e_(pos_j)`` (the unit seeds of a
        total Jacobian without coloring): `solve_many` without building the n x k right-hand sides or gathering
        the whole solutions, ``chunk`` columns at a time (a few MB of solutions at once)."""
        lorder, linv, invd, _, _ = self._level_blocks()
        pos, val = np.asarray(pos, dtype=np.int64), np.asarray(val, dtype=float)
        want = linv[np.asarray(rows, dtype=np.int64)]
        out = np.empty((want.size, pos.size))
        for a in range(0, pos.size, chunk):
            lp = linv[pos[a:a + chunk]]
            x = np.zeros((lorder.size, lp.size))
            x[lp, np.arange(lp.size)] = val[a:a + chunk] * invd[lp]
            self._substitute(x, trans)
            out[:, a:a + lp.size] = x[want]
        return out

    def _substitute(self, x, trans):
        """The substitution of `solve_many`, in place on ``x`` (level order, right-hand sides already scaled
        by the inverse diagonal): level by level forward ('N') or backward ('T')."""
        _, _, _, fwd, rev = self._level_blocks()
        if trans == 'N':
            for s, e, block in fwd:
                x[s:e] -= block @ x[:s]
        else:
            for s, e, block in reversed(rev):
                x[s:e] -= block @ x[e:]

    def _level_blocks(self):
        """(level order, its inverse, the inverse diagonal in level order, forward blocks, transposed blocks)
        with this matrix's values: per level
        ``(start, stop, rows of the off-diagonal part scaled by the inverse diagonal)`` over the earlier
        (forward) or later (transposed) levels' unknowns."""
        if self._blocks is None:
            plan = level_plan(self._level_cache)
            invd = 1.0 / self._values[plan["dpos"]]
            blocks = []
            for part in ("fwd", "rev"):
                blocks.append([(s, e, csr_matrix((self._values[gather] * invd[rows], indices, indptr), shape=shape))
                               for s, e, gather, rows, indices, indptr, shape in plan[part]])
            self._blocks = (plan["lorder"], plan["linv"], invd, *blocks)
        return self._blocks


def _levels(row, col, n):
    """The level of each of n unknowns of an acyclic structure whose unknown row[k] depends on col[k]: 0 for
    one that depends on none, else one more than the highest level it depends on (Kahn's algorithm, a whole
    level at a time); None if the structure has a cycle."""
    deps = csc_matrix((np.ones(row.size), (row, col)), shape=(n, n))       # column j: the unknowns j feeds
    count = np.bincount(row, minlength=n)
    level = np.full(n, -1, dtype=np.int64)
    ready, k, placed = np.flatnonzero(count == 0), 0, 0
    while ready.size:
        level[ready] = k
        placed += ready.size
        sinks = deps[:, ready].indices
        count -= np.bincount(sinks, minlength=n)
        cand = np.unique(sinks)
        ready, k = cand[count[cand] == 0], k + 1
    return level if placed == n else None


def level_plan(cache):
    """The level schedule of an acyclic structure (made once per structure, kept in `cache`, the plan's
    dict holding its off-diagonal entries): an unknown's level is one more than the highest level among the
    unknowns it depends on, so the unknowns of one level are independent of each other. Returns the cache
    with ``lorder`` (the unknowns by level), ``linv``, ``dpos`` (the diagonal's value positions in level
    order) and per level, forward (``fwd``: dependencies on earlier levels) and transposed (``rev``: on later ones),
    ``(start, stop, value positions, row of each value, indices, indptr, shape)`` of its CSR block."""
    if "fwd" in cache:
        return cache
    row, col, pos, diag_pos = cache["coo"]
    n, level, lorder, linv = diag_pos.size, cache["level"], cache["lorder"], cache["linv"]
    bounds = np.searchsorted(level[lorder], np.arange(level.max(initial=-1) + 2))
    cache["dpos"] = diag_pos[lorder]
    lower = csc_matrix((pos + 1.0, (linv[row], linv[col])), shape=(n, n)).tocsr()
    for part, mat in (("fwd", lower), ("rev", lower.T.tocsr())):
        mat.sort_indices()
        blocks = []
        for s, e in zip(bounds[:-1], bounds[1:]):
            lo, hi = mat.indptr[s], mat.indptr[e]
            if hi == lo:
                continue
            indptr = (mat.indptr[s:e + 1] - lo).astype(np.intc)
            first = 0 if part == "fwd" else e
            shape = (e - s, s if part == "fwd" else n - e)
            rows = np.repeat(np.arange(s, e), np.diff(indptr))
            blocks.append((s, e, mat.data[lo:hi].astype(np.int64) - 1, rows,
                           (mat.indices[lo:hi] - first).astype(np.intc), indptr, shape))
        cache[part] = blocks
    return cache


try:                                # SciPy's SuperLU triangular solve (behind spsolve_triangular)
    from scipy.sparse.linalg._dsolve._superlu import gstrs as _gstrs
except ImportError:  # pragma: no cover - another SciPy: the natural-order LU instead
    _gstrs = None
_EMPTY_F, _EMPTY_I = np.zeros(0), np.zeros(0, dtype=np.intc)


#: OpenMDAO sub-Jacobian classes whose COO data (``get_as_coo_data``) is their ``info['val']`` (flattened), in
#: the same order: the scatter reads it directly, without ``as_coo_info`` building the rows and columns again
#: on every linearisation (a dense sub-Jacobian's by ``np.repeat``/``np.tile``, a declared-rows one's by
#: ``src_indices[cols]``). Any other class goes through ``get_as_coo_data``; tests/drivers/test_linear.py checks
#: that both give the same values for every sub-Jacobian of a trajectory model.
_VAL_IS_COO_DATA = frozenset({"DenseSubjac", "OMCOOSubjac", "DiagonalSubjac"})


class ScatterAssembly:
    """
    Replacement of an assembled Jacobian's ``_update_matrix`` for its CSC matrices: one buffer, one scatter.

    Parameters
    ----------
    jac : openmdao Jacobian
        The assembled Jacobian whose ``_update_matrix`` (an instance attribute now) this wraps.
    """

    def __init__(self, jac):
        self._original = jac._update_matrix
        self._plans = {}

    @classmethod
    def install(cls, jac):
        """Put a `ScatterAssembly` on `jac` (its next updates use it)."""
        jac._update_matrix = cls(jac)

    @staticmethod
    def _plan(matrixobj):
        """(sub-Jacobians and their COO slices, per-entry unit factors or None, CSC index of each COO entry,
        whether two entries share a CSC slot), or None for a matrix this does not handle."""
        idx = getattr(matrixobj, '_coo_to_csc_map', None)
        if idx is None or not hasattr(matrixobj, '_coo_slices'):
            return None
        items = [(sub, sub.info if type(sub).__name__ in _VAL_IS_COO_DATA else None, matrixobj._coo_slices[sub.key])
                 for sub in matrixobj._submats.values()]
        factor = np.ones(idx.size)
        for sub, _, sl in items:
            if sub.factor is not None:
                factor[sl] = sub.factor
        shared = np.unique(idx).size != idx.size or idx.size != matrixobj._matrix.nnz
        return items, (None if np.all(factor == 1.0) else factor), idx, shared, np.empty(idx.size)

    def __call__(self, matrixobj, randgen, dtype):
        if randgen is not None or not np.issubdtype(dtype, np.floating) \
                or matrixobj._matrix.dtype != np.float64:
            return self._original(matrixobj, randgen, dtype)
        key = id(matrixobj)
        if key not in self._plans:
            self._plans[key] = (matrixobj, self._plan(matrixobj))
        plan = self._plans[key][1]
        if plan is None:
            return self._original(matrixobj, randgen, dtype)
        items, factor, idx, shared, buf = plan
        matrixobj._pre_update(dtype)
        for sub, info, sl in items:
            buf[sl] = sub.get_as_coo_data(None) if info is None else info['val'].ravel()
        if factor is not None:
            buf *= factor
        data = matrixobj._matrix.data
        if shared:
            data[:] = np.bincount(idx, weights=buf, minlength=data.size)
        else:
            data[idx] = buf
        matrixobj._post_update()
