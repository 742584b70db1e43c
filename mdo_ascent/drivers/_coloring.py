"""Fast total-derivative coloring for `IpoptDriver`.

OpenMDAO's dynamic total coloring (3.45.1) at about 3,000 design variables of a Dymos problem took
28 s on this machine: 14 s to compute the sparsity from three full total Jacobians (thousands of
linear solves each) and 14 s for the coloring itself (a bidirectional coloring plus fwd and rev
fallbacks, each a greedy written as Python loops over colors).  That cost is paid before the first
IPOPT iteration; in a prototype that let OpenMDAO color lazily it showed up as IPOPT's
"InitializeIterates".

This module computes the sparsity from ``num_full_jacs`` full Jacobians (default 1: OpenMDAO
fills every partial subjacobian with random values in [1, 2) while doing it, so a structural
nonzero is missed only by an exact cancellation), each with one batched solve of all its seeds where the
model's solver offers it (`batched_total_jac_sparsity`), and colors it with a vectorised greedy
(largest-first and natural orders, forward and reverse; the cheapest is kept).  The result is an
ordinary OpenMDAO ``Coloring`` installed on the driver, so the rest of OpenMDAO uses it as if it had
computed it.
"""
import datetime
import time

import numpy as np
from scipy.sparse import coo_matrix, csc_matrix, csr_matrix

from openmdao.core.total_jac import _TotalJacInfo
from openmdao.utils import coloring as _cmod

from mdo_ascent.drivers._totals import linearized


def greedy_column_groups(J):
    """
    Partition the columns of sparse J into structurally orthogonal groups.

    Parameters
    ----------
    J : scipy sparse matrix
        Boolean sparsity pattern.

    Returns
    -------
    list of list of int
        Column groups; no two columns of a group share a nonzero row.
    """
    B = csc_matrix(J, dtype=np.float64)
    B.data[:] = 1.0
    adj = (B.T @ B).tocsr()          # column intersection graph (includes the diagonal)
    n = adj.shape[0]
    degree = np.diff(adj.indptr)
    best = None
    for order in (np.argsort(-degree, kind='stable'), np.arange(n)):
        colors = np.full(n, -1, dtype=np.int64)
        ncolors = 0
        indptr, indices = adj.indptr, adj.indices
        for c in order:
            used = colors[indices[indptr[c]:indptr[c + 1]]]
            used = used[used >= 0]
            if used.size == 0:
                color = 0
            else:
                mark = np.zeros(ncolors + 1, dtype=bool)
                mark[used] = True
                color = int(np.argmin(mark))  # first unused color (ncolors if all used)
            colors[c] = color
            if color == ncolors:
                ncolors += 1
        if best is None or ncolors < best[0]:
            best = (ncolors, colors)
    ncolors, colors = best
    order = np.argsort(colors, kind='stable')
    bounds = np.searchsorted(colors[order], np.arange(ncolors + 1))
    return [order[bounds[k]:bounds[k + 1]].tolist() for k in range(ncolors)]


def _nonzeros_per_column(J):
    Jc = csc_matrix(J)
    Jc.sort_indices()
    return [Jc.indices[Jc.indptr[c]:Jc.indptr[c + 1]].tolist() for c in range(Jc.shape[1])]


def _nonzeros_per_row_of_columns(Jc, n):
    """Nonzero rows of each of the n columns of CSC matrix Jc (an empty list for an empty column)."""
    Jc.sort_indices()
    return [Jc.indices[Jc.indptr[c]:Jc.indptr[c + 1]].tolist() for c in range(n)]


#: a row is a candidate for the reverse part of `dense_row_split` when it has more than this many times the
#: median row's nonzeros (Delta III: max 14 vs ~8, no split tried; seed: W rows ~100x the median)
DENSE_ROW_FACTOR = 4.0


def dense_row_split(J, candidates=8):
    """
    The cheapest direct bidirectional coloring that solves the densest rows in reverse mode.

    Rows with more than ``k`` nonzeros are colored by rows (reverse solves, structurally orthogonal within
    those rows), all the other nonzeros by columns (forward solves, orthogonal within the other rows): a
    direct coloring (no substitution), whatever ``k``. A few ``k`` above `DENSE_ROW_FACTOR` times the
    median row count are tried; the one with the fewest solves is returned.

    Parameters
    ----------
    J : scipy sparse matrix
        Boolean sparsity pattern.
    candidates : int
        How many thresholds ``k`` to try.

    Returns
    -------
    (int, list, list, ndarray) or None
        (solves, forward column groups, reverse row groups, boolean mask of the reverse rows), or None if
        no row is denser than the others.
    """
    Jr = csr_matrix(J, dtype=np.float64)
    Jr.data[:] = 1.0
    counts = np.diff(Jr.indptr)
    if counts.size == 0 or counts.max() <= DENSE_ROW_FACTOR * max(np.median(counts), 1.0):
        return None                 # no row much denser than the typical one: nothing to split off
    levels = np.unique(counts)
    levels = levels[levels > DENSE_ROW_FACTOR * max(np.median(counts), 1.0)]
    best = None
    for k in np.unique(levels[np.linspace(0, levels.size - 1, min(candidates, levels.size)).astype(int)] - 1):
        dense = counts > k
        if not dense.any():
            continue
        Jf = Jr[~dense]
        Jd = Jr[dense]
        col_counts = np.diff(csc_matrix(Jf).indptr)
        fwd = [g for g in greedy_column_groups(Jf) if col_counts[g].any()] if Jf.nnz else []
        rev_local = greedy_column_groups(Jd.T)
        rows = np.flatnonzero(dense)
        rev = [rows[g].tolist() for g in rev_local]
        solves = len(fwd) + len(rev)
        if best is None or solves < best[0]:
            best = (solves, fwd, rev, dense)
    return best


def coloring_from_sparsity(J, mode='auto'):
    """
    Build an OpenMDAO Coloring: forward, reverse, or (mode 'auto') a dense-row bidirectional split,
    whichever needs the fewest solves.

    Parameters
    ----------
    J : scipy sparse matrix
        Boolean total-Jacobian sparsity (rows: responses, columns: design variables).
    mode : str
        'fwd', 'rev' or 'auto' (the cheapest of forward, reverse and `dense_row_split`).

    Returns
    -------
    Coloring
        The coloring (its ``_meta`` has 'coloring_time').
    """
    t0 = time.perf_counter()
    J = coo_matrix(J)
    coloring = _cmod.Coloring(sparsity=J)
    fwd = greedy_column_groups(J) if mode in ('fwd', 'auto') else None
    rev = greedy_column_groups(J.T) if mode in ('rev', 'auto') else None
    split = dense_row_split(J) if mode == 'auto' else None
    options = [(len(g), kind) for g, kind in ((fwd, 'fwd'), (rev, 'rev')) if g is not None]
    if split is not None:
        options.append((split[0], 'split'))
    kind = min(options)[1]
    if kind == 'fwd':
        coloring._fwd = (fwd, _nonzeros_per_column(J))
    elif kind == 'rev':
        coloring._rev = (rev, _nonzeros_per_column(J.T))
    else:
        _, fwd, rev, dense = split
        Jr = csr_matrix(J)
        keep = np.where(dense, 0.0, 1.0)
        Jf = csc_matrix(csr_matrix(Jr.multiply(keep[:, None])))
        Jf.eliminate_zeros()
        Jd = csr_matrix(Jr.multiply((1.0 - keep)[:, None]))
        Jd.eliminate_zeros()
        coloring._fwd = (fwd, _nonzeros_per_row_of_columns(Jf, J.shape[1]))
        coloring._rev = (rev, _nonzeros_per_row_of_columns(csc_matrix(Jd.T), J.shape[0]))
        coloring._subtractions = None
    coloring._meta['coloring_time'] = time.perf_counter() - t0
    return coloring


def fast_total_coloring(driver, num_full_jacs=1):
    """
    Compute and install a total coloring on ``driver``; return it, or None if not applicable.

    Not applicable (None, OpenMDAO's own coloring is used instead) when the model approximates
    its totals (``approx_totals``) or runs without derivatives.

    Parameters
    ----------
    driver : Driver
        The driver (after the model has been run once at the initial point).
    num_full_jacs : int
        Number of full total Jacobians used to find the sparsity.

    Returns
    -------
    Coloring or None
        The coloring (installed on the driver unless it improves on no coloring by less than the
        declared ``min_improve_pct``; its sparsity is still valid then).
    """
    problem = driver._problem()
    model = problem.model
    if model._approx_schemes or not model._use_derivatives:
        return None
    info = driver._coloring_info
    ofs, wrts, _ = model._get_totals_metadata(driver, None, None)
    driver._total_jac = None
    found = batched_total_jac_sparsity(problem, driver, list(ofs), list(wrts), num_full_jacs, info.tol, info.orders)
    if found is None:               # OpenMDAO's: one linear solve per design variable or response
        found = _cmod._get_total_jac_sparsity(
            problem, num_full_jacs=num_full_jacs, tol=info.tol, orders=info.orders, setup=False,
            run_model=False, of=list(ofs), wrt=list(wrts), driver=driver)
    J, sparsity_info = found
    driver._total_jac = None

    mode = problem._orig_mode if problem._orig_mode in ('fwd', 'rev') else 'auto'
    coloring = coloring_from_sparsity(J, mode)
    coloring._row_vars = list(ofs)
    coloring._row_var_sizes = [m['size'] for m in ofs.values()]
    coloring._col_vars = list(wrts)
    coloring._col_var_sizes = [m['size'] for m in wrts.values()]
    coloring._meta.update(sparsity_info)
    coloring._resolver = model._resolver
    coloring._meta['timestamp'] = datetime.datetime.now().strftime("%Y-%m-%d %H:%M:%S")
    coloring._meta['source'] = problem._metadata['pathname']
    info.coloring = coloring
    driver._setup_tot_jac_sparsity(coloring)
    driver._total_jac = None
    return coloring


def batched_total_jac_sparsity(problem, driver, of, wrt, num_full_jacs, tol, orders):
    """
    OpenMDAO's `_get_total_jac_sparsity` (3.45) with every seed of a full total Jacobian solved at once.

    OpenMDAO computes each of the ``num_full_jacs`` random Jacobians with one linear solve, and one pass
    through its vectors, per design variable (forward) or response (reverse): on Delta III about a third of
    a second before the first iteration. Here the same seeds (OpenMDAO's, at the positions its setters use) are
    solved together by the model's triangular factor (`linear.TriangularSolve.solve_seeds`, only the rows the
    Jacobian reads) and placed by OpenMDAO's solution-to-Jacobian map, then scaled, normalised and thresholded
    as OpenMDAO does; the first and last seed of each mode are solved OpenMDAO's way too, as a check.

    Returns
    -------
    (coo_matrix, dict) or None
        OpenMDAO's (sparsity, metadata), the metadata's 'batched' True; None where the model's linear solver
        has no ``solve_seeds``, scales, caches linear solutions or seeds anything but single indices, or the
        check differs (the caller then uses OpenMDAO's).
    """
    model = problem.model
    ln_solver = model._linear_solver
    if not (ln_solver is not None and getattr(ln_solver, '_lin_rhs_checker', None) is None
            and not model._has_output_scaling and not model._has_resid_scaling and model.comm.size == 1):
        return None
    info = driver._coloring_info
    start = time.perf_counter()
    full = None
    with _cmod._compute_total_coloring_context(problem, info):
        try:
            for _ in range(num_full_jacs):
                J = _batched_totals(problem, driver, model, of, wrt, info.use_scaling)
                if J is None:
                    return None
                full = np.abs(J) if full is None else full + np.abs(J)
        finally:
            driver._total_jac = None
    # what `_get_total_jac_sparsity` does with its sum
    full *= 1.0 / np.max(full)
    meta = _cmod._tol_sweep(full, tol, orders)
    meta.update(J_shape=full.shape, nz_entries=np.count_nonzero(full), num_full_jacs=num_full_jacs,
                sparsity_time=time.perf_counter() - start, type='total', batched=True)
    meta['class'] = type(problem).__name__
    meta['pathname'] = problem._metadata['pathname']
    rows, cols = np.nonzero(full > meta['good_tol'])
    return coo_matrix((np.ones(rows.size, dtype=bool), (rows, cols)), shape=full.shape), meta


def _batched_totals(problem, driver, model, of, wrt, driver_scaling):
    """One total Jacobian (dense array) of the model at its current point, as `_TotalJacInfo.compute_totals`
    without coloring computes it (single seeds, ``simple_single_jac_scatter``), its linear solves done at once
    per mode (`linear.TriangularSolve.solve_seeds`); None if not applicable or the check fails (see
    `batched_total_jac_sparsity`)."""
    tj = _TotalJacInfo(problem, of, wrt, 'array', approx=False, driver_scaling=driver_scaling, coloring_info=False)
    if tj.simul_coloring is not None or tj.jac_scratch is not None or not tj.get_remote:
        return None
    with linearized(tj, model) as lu:
        if not hasattr(lu, 'solve_seeds') or model._get_assembled_jac() is None:
            return None
        tj.J[:] = 0.0
        for mode in tj.modes:
            seeds = []
            for _, (imeta, idx_iter) in tj.idx_iter_dict[mode].items():
                for inds, input_setter, jac_setter, itermeta in idx_iter(imeta, mode):
                    if (getattr(input_setter, '__func__', None) is not type(tj).single_input_setter
                            or getattr(jac_setter, '__func__', None) is not type(tj).single_jac_setter
                            or tj.in_idx_map[mode][inds][0] or tj.in_loc_idxs[mode][inds] < 0):
                        return None     # anything but a plain single seed (cached, parallel): OpenMDAO's
                    seeds.append((inds, input_setter, itermeta))
            if not seeds:
                continue
            idx = np.array([i for i, _, _ in seeds], dtype=np.int64)
            deriv_idxs, jac_idxs, _ = tj.sol2jac_map[mode]
            deriv_idxs, jac_idxs = np.asarray(deriv_idxs), np.asarray(jac_idxs)
            x = lu.solve_seeds(np.asarray(tj.in_loc_idxs[mode])[idx], np.asarray(tj.seeds[mode])[idx],
                               deriv_idxs, 'N' if mode == 'fwd' else 'T')
            for j in sorted({0, len(seeds) - 1}):        # the check: OpenMDAO's own solve of two seeds
                if not _same_solution(_openmdao_solve(tj, model, mode, *seeds[j])[deriv_idxs], x[:, j]):
                    return None
            if mode == 'fwd':
                tj.J[jac_idxs[:, None], idx[None, :]] = x
            else:
                tj.J[idx[:, None], jac_idxs[None, :]] = x.T
            tj.nsolves += len(seeds)
        tj._apply_unit_scaling(tj.J_dict)
        if tj.has_scaling:
            driver._autoscaler.apply_jac_scaling(tj.J_dict)
    return tj.J


def _openmdao_solve(tj, model, mode, i, input_setter, itermeta):
    """OpenMDAO's linear solve of seed `i` (as `_TotalJacInfo.compute_totals` makes it): the solution vector."""
    input_setter(i, itermeta, mode)
    model._problem_meta['seed_vars'] = itermeta['seed_vars']
    fwd = mode == 'fwd'
    with tj.relevance.seeds_active(fwd_seeds=itermeta['seed_vars'] if fwd else None,
                                   rev_seeds=None if fwd else itermeta['seed_vars']):
        with model._scaled_context_all():
            model._solve_linear(mode)
    model._problem_meta['seed_vars'] = None
    return tj.output_vec[mode].asarray()


def _same_solution(a, b, rtol=1e-10):
    """Whether two solutions agree to rtol of the largest entry."""
    return bool(np.max(np.abs(a - b), initial=0.0) <= rtol * max(np.max(np.abs(b), initial=0.0), 1e-300))
