"""Tests of the fast total coloring used by IpoptDriver (mdo_ascent/drivers/_coloring.py)."""
import numpy as np
import pytest
from scipy.sparse import random as sprandom

from mdo_ascent.drivers._coloring import greedy_column_groups, coloring_from_sparsity

from .problems import assert_same_totals, brachistochrone, seed_at_start


@pytest.mark.parametrize('seed', [0, 1, 2])
def test_greedy_groups_are_structurally_orthogonal(seed):
    J = sprandom(60, 80, density=0.05, random_state=seed, format='csc')
    J.data[:] = 1.0
    groups = greedy_column_groups(J)
    assert sorted(c for g in groups for c in g) == list(range(80))
    dense = J.toarray() != 0
    for g in groups:
        # no row has two nonzeros among the columns of one group
        assert dense[:, g].sum(axis=1).max() <= 1


def test_banded_matrix_needs_bandwidth_colors():
    n = 50
    J = np.zeros((n, n))
    for k in (-1, 0, 1):
        J += np.eye(n, k=k)
    coloring = coloring_from_sparsity(J != 0, mode='fwd')
    assert coloring.total_solves() == 3
    # compressed-Jacobian recovery with these groups reproduces the matrix
    vals = np.random.default_rng(3).uniform(1, 2, (n, n)) * (J != 0)
    rebuilt = np.zeros_like(vals)
    for cols in coloring.color_iter('fwd'):
        compressed = vals[:, cols].sum(axis=1)
        for c in cols:
            rows = np.nonzero(J[:, c])[0]
            rebuilt[rows, c] = compressed[rows]
    assert np.array_equal(rebuilt, vals)


def _brachistochrone(name, coloring):
    return brachistochrone(name, transcription='gauss-lobatto', num_segments=8, solver=False, coloring=coloring)


def test_fast_coloring_matches_openmdao_sparsity():
    res = {}
    for kind in ('fast', 'openmdao'):
        p = _brachistochrone(f'brach_col_{kind}', kind)
        p.run_driver()
        rows, cols = p.driver.jacobianstructure()
        res[kind] = (set(zip(rows.tolist(), cols.tolist())),
                     p.driver._coloring_info.coloring.total_solves(),
                     float(p.get_val('traj.phase0.timeseries.time')[-1, 0]))
    assert res['fast'][0] == res['openmdao'][0]
    assert res['fast'][1] <= res['openmdao'][1] + 2
    assert abs(res['fast'][2] - 1.8016) < 2e-3
    assert abs(res['fast'][2] - res['openmdao'][2]) < 1e-6


def _recover(coloring, vals):
    """Rebuild a Jacobian from compressed forward and reverse products, as OpenMDAO's jac setters do."""
    rebuilt = np.zeros_like(vals)
    if coloring._fwd:
        for cols in coloring.color_iter('fwd'):
            compressed = vals[:, cols].sum(axis=1)
            for c in cols:
                rows = coloring.get_row_col_map('fwd')[c]
                rebuilt[rows, c] = compressed[rows]
    if coloring._rev:
        for rows in coloring.color_iter('rev'):
            compressed = vals[rows, :].sum(axis=0)
            for r in rows:
                cols = coloring.get_row_col_map('rev')[r]
                rebuilt[r, cols] = compressed[cols]
    return rebuilt


def test_dense_rows_and_columns_get_a_cheap_bidirectional_coloring():
    """A banded Jacobian plus two dense rows (like the stability criterion W) and one dense column (like a
    free phase duration): forward needs ~n colors, reverse ~n, the dense-row split 3 + 1 + 2."""
    n = 60
    J = np.zeros((n + 2, n))
    for k in (-1, 0, 1):
        J[:n] += np.eye(n, k=k)
    J[n:, :] = 1.0              # dense rows
    J[:, 7] = 1.0               # a dense column
    coloring = coloring_from_sparsity(J != 0, mode='auto')
    assert coloring._fwd is not None and coloring._rev is not None
    assert coloring.total_solves() <= 7
    assert coloring_from_sparsity(J != 0, mode='fwd').total_solves() == n
    vals = np.random.default_rng(4).uniform(1, 2, J.shape) * (J != 0)
    assert np.array_equal(_recover(coloring, vals), vals)


@pytest.mark.parametrize('seed', [0, 1, 2])
def test_split_coloring_recovers_random_jacobians(seed):
    rng = np.random.default_rng(seed)
    J = (sprandom(80, 70, density=0.04, random_state=seed).toarray() != 0)
    J[rng.choice(80, 4, replace=False)] = rng.uniform(size=(4, 70)) < 0.8     # a few dense rows
    J[:, rng.choice(70, 2, replace=False)] = True                          # and dense columns
    coloring = coloring_from_sparsity(J, mode='auto')
    vals = rng.uniform(1, 2, J.shape) * J
    assert np.array_equal(_recover(coloring, vals), vals)
    assert coloring.total_solves() <= min(coloring_from_sparsity(J, mode=m).total_solves() for m in ('fwd', 'rev'))


def test_split_coloring_gives_the_uncolored_totals_of_the_seed_ascent():
    """The seed ascent (stability rows, free durations) gets the split coloring from the driver, and its
    colored totals equal OpenMDAO's totals computed without any coloring."""
    prob = seed_at_start('seed_split_coloring')
    drv = prob.driver
    coloring = drv._coloring_info.coloring
    assert coloring._fwd is not None and coloring._rev is not None and drv._sparse_totals is not None
    drv._x_jac = None
    drv._ensure_totals(drv._dv_array(), record=False)
    J = prob.compute_totals(of=drv._nl_responses, wrt=drv._dv_names, return_format='array',
                            driver_scaling=True, coloring_info=False)
    assert_same_totals((drv._grad_f, drv._jac_buffer[:drv._jac_nnz_nl]), (J[0], J.reshape(-1)[drv._jac_flat]))
    # and nothing outside the structure IPOPT was given
    outside = np.ones(J.size, bool)
    outside[drv._jac_flat] = False
    outside[:J.shape[1]] = False
    assert np.max(np.abs(J.reshape(-1)[outside])) == 0.0


def test_batched_sparsity_is_openmdaos():
    """`batched_total_jac_sparsity` (all seeds of a random total Jacobian solved at once) finds OpenMDAO's own
    sparsity (`_get_total_jac_sparsity`), its tolerance too, on the seed ascent; a model whose linear solver has no
    batched solve is left to OpenMDAO (None)."""
    from openmdao.utils import coloring as cmod

    from mdo_ascent.drivers._coloring import batched_total_jac_sparsity
    prob = seed_at_start('seed_batched_sparsity')
    drv = prob.driver
    ofs, wrts, _ = prob.model._get_totals_metadata(drv, None, None)
    info = drv._coloring_info
    for n in (1, 2):
        ours = batched_total_jac_sparsity(prob, drv, list(ofs), list(wrts), n, info.tol, info.orders)
        ref = cmod._get_total_jac_sparsity(prob, num_full_jacs=n, tol=info.tol, orders=info.orders,
                                           of=list(ofs), wrt=list(wrts), driver=drv)
        assert ours is not None and ours[1]['batched']
        assert ours[0].shape == ref[0].shape and ours[0].nnz == ref[0].nnz > 0
        assert (ours[0].tocsr() != ref[0].tocsr()).nnz == 0
        assert ours[1]['good_tol'] == ref[1]['good_tol'] and ours[1]['nz_entries'] == ref[1]['nz_entries']
    p = _brachistochrone('brach_batched_sparsity', 'fast')
    p.final_setup()
    p.run_model()
    ofs, wrts, _ = p.model._get_totals_metadata(p.driver, None, None)
    assert batched_total_jac_sparsity(p, p.driver, list(ofs), list(wrts), 1, 1e-25, 20) is None
