"""Tests of mdo_ascent.drivers._totals.SparseTotals: the colored totals it hands IPOPT equal OpenMDAO's dense
compute_totals gathered at the same nonzeros."""
import numpy as np
import pytest

from .problems import assert_same_totals, brachistochrone, seed_at_start, sparse_and_dense_totals


@pytest.mark.parametrize('units', [False, True])
def test_sparse_totals_equal_openmdao_dense_totals(units):
    """SparseTotals (the default) hands IPOPT the same gradient and Jacobian values as OpenMDAO's dense
    compute_totals + gather, on a Dymos problem with driver scaling (objective scaler, state refs) and,
    with units=True, a response in units other than the model's (unit scaling)."""
    p = brachistochrone(f'brach_sparse_totals_{units}', num_segments=6, units=units)
    p.driver.opt_settings['max_iter'] = 0
    p.run_driver()
    drv = p.driver
    assert bool(drv._sparse_totals[0]._tj._resp_unit_scalers) == units     # ft/s constraint on m/s
    sparse, dense = sparse_and_dense_totals(drv)
    assert np.count_nonzero(sparse[1]) > 100
    assert_same_totals(sparse, dense)


def test_sparse_totals_bidirectional_coloring_of_the_seed_ascent():
    """The seed ascent (stability criterion: dense rows; free durations: dense columns) gets a bidirectional
    coloring: SparseTotals handles both modes and matches the dense path."""
    prob = seed_at_start('seed_sparse_totals_bidir')     # keep it: the driver only holds a weak reference
    drv = prob.driver
    coloring = drv._coloring_info.coloring
    assert coloring._fwd is not None and coloring._rev is not None
    assert drv._sparse_totals[0].batched            # the solves of each mode in one solve_many (checked once)
    sparse, dense = sparse_and_dense_totals(drv)
    assert np.count_nonzero(sparse[1]) > 500
    assert_same_totals(sparse, dense)


def test_batched_solves_that_disagree_are_not_used(monkeypatch):
    """The first compute checks the batched solves against the per-color ones: a `solve_many` that gives other
    numbers is never used, and the totals stay OpenMDAO's."""
    from mdo_ascent.drivers.linear import TriangularSolve
    good = TriangularSolve.solve_many
    monkeypatch.setattr(TriangularSolve, 'solve_many', lambda self, b, trans='N': 1.001 * good(self, b, trans))
    prob = seed_at_start('seed_sparse_totals_bad_batch')
    drv = prob.driver
    assert drv._sparse_totals[0].batched is False
    sparse, dense = sparse_and_dense_totals(drv)
    assert_same_totals(sparse, dense)
