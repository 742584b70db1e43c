"""FeedForwardDirectSolver: same totals as om.DirectSolver, cheaper LU, fallback on implicit models."""
import numpy as np
import openmdao.api as om
import pytest
from numpy.testing import assert_allclose

from mdo_ascent import trajectory as T
from mdo_ascent.drivers.linear import FeedForwardDirectSolver
from mdo_ascent.mission import load_mission
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]


def _totals(mission, solver, name):
    prob = T.build_problem(mission, num_segments=2, name=name, driver=True)
    prob.model.linear_solver = solver
    prob.setup(force_alloc_complex=False)
    T.set_initial_guess(prob, mission)
    prob.run_model()
    of = list(prob.driver._responses)
    wrt = list(prob.driver._designvars)
    return prob, prob.compute_totals(of=of, wrt=wrt, return_format="array")


def test_same_totals_as_openmdao_direct_solver_on_an_ascent():
    m = load_mission(ROOT / "problems" / "delta3_gto.toml")
    solver = FeedForwardDirectSolver()
    prob, J = _totals(m, solver, "t_ffds_fast")
    _, J_ref = _totals(m, om.DirectSolver(assemble_jac=True), "t_ffds_ref")
    assert solver.fallbacks == 0                         # the trajectory model is feed-forward
    assert np.count_nonzero(J) > 1000
    assert_allclose(J, J_ref, rtol=1e-9, atol=1e-12 * np.max(np.abs(J_ref)))


class _Implicit(om.ImplicitComponent):
    """x^2 - a = 0."""

    def setup(self):
        self.add_input("a", 2.0)
        self.add_output("x", 1.0)
        self.declare_partials("x", ["a", "x"])

    def apply_nonlinear(self, inputs, outputs, residuals):
        residuals["x"] = outputs["x"] ** 2 - inputs["a"]

    def solve_nonlinear(self, inputs, outputs):
        outputs["x"] = np.sqrt(inputs["a"])

    def linearize(self, inputs, outputs, J):
        J["x", "a"] = -1.0
        J["x", "x"] = 2.0 * outputs["x"]


class _Lagrange(om.ImplicitComponent):
    """The KKT system of min y^2 s.t. y = c: residuals with a zero diagonal (dR_lam/dlam = 0)."""

    def setup(self):
        self.add_input("c", 3.0)
        self.add_output("y", 0.0)
        self.add_output("lam", 0.0)
        self.declare_partials("y", ["y", "lam"])
        self.declare_partials("lam", ["y", "c"])

    def apply_nonlinear(self, inputs, outputs, residuals):
        residuals["y"] = 2.0 * outputs["y"] + outputs["lam"]
        residuals["lam"] = outputs["y"] - inputs["c"]

    def solve_nonlinear(self, inputs, outputs):
        outputs["y"] = inputs["c"]
        outputs["lam"] = -2.0 * inputs["c"]

    def linearize(self, inputs, outputs, J):
        J["y", "y"] = 2.0
        J["y", "lam"] = 1.0
        J["lam", "y"] = 1.0
        J["lam", "c"] = -1.0


@pytest.mark.parametrize("comp, out, expected", [(_Implicit, "x", 0.5 / np.sqrt(2.0)), (_Lagrange, "lam", -2.0)])
def test_implicit_models_still_solve(comp, out, expected):
    """Implicit components (a Newton-like diagonal; a zero diagonal in _Lagrange): the totals are exact."""
    p = om.Problem(name=f"t_ffds_{comp.__name__}", reports=False)
    inp = "a" if comp is _Implicit else "c"
    p.model.add_subsystem("ivc", om.IndepVarComp("p", 2.0 if comp is _Implicit else 3.0))
    p.model.add_subsystem("c", comp())
    p.model.connect("ivc.p", f"c.{inp}")
    p.model.linear_solver = FeedForwardDirectSolver()
    p.setup()
    p.run_model()
    J = p.compute_totals(of=[f"c.{out}"], wrt=["ivc.p"], return_format="array")
    assert J[0, 0] == pytest.approx(expected, rel=1e-12)


def test_an_unstable_natural_factorisation_is_rejected():
    """Diagonal pivots without pivoting blow up on [[1e-20, 1], [1, 1]]: the residual check refuses the
    factors (the solver then uses OpenMDAO's partial-pivoting LU)."""
    from scipy.sparse import csc_matrix
    from mdo_ascent.drivers.linear import _natural_lu
    assert _natural_lu(csc_matrix(np.array([[1e-20, 1.0], [1.0, 1.0]])), 1e-10) is None
    lu = _natural_lu(csc_matrix(np.array([[-1.0, 0.0], [3.0, -1.0]])), 1e-10)
    assert_allclose(lu.solve(np.array([1.0, 1.0])), [-1.0, -4.0], rtol=1e-15)


def test_scatter_assembly_gives_openmdaos_matrix():
    """The assembled model matrix of an ascent (unit conversions, shared entries) from ScatterAssembly equals
    OpenMDAO's own per-sub-Jacobian update, at a second linearisation (the first installs it); the
    sub-Jacobians it reads directly (`linear._VAL_IS_COO_DATA`) hold exactly OpenMDAO's COO data."""
    from mdo_ascent.drivers.linear import ScatterAssembly
    m = load_mission(ROOT / "problems" / "seed_two_stage.toml")
    mats = []
    for scatter in (True, False):
        solver = FeedForwardDirectSolver(scatter_assembly=scatter)
        prob = T.build_problem(m, num_segments=2, name=f"t_ffds_scatter_{scatter}", driver=True)
        prob.model.linear_solver = solver
        prob.setup()
        T.set_initial_guess(prob, m)
        prob.run_model()
        for _ in range(2):
            prob.model.run_linearize()
        jac = prob.model._get_assembled_jac()
        assert isinstance(jac.__dict__.get("_update_matrix"), ScatterAssembly) == scatter
        if scatter:                                      # and it handled the matrix (no fallback)
            assert [p is not None for _, p in jac._update_matrix._plans.values()] == [True]
            (_, plan), = jac._update_matrix._plans.values()
            direct = [(sub, info) for sub, info, _ in plan[0] if info is not None]    # read as info['val']
            assert len(direct) > 0.9 * len(plan[0])
            for sub, info in direct:                     # ... which is exactly OpenMDAO's COO data
                assert np.array_equal(info["val"].ravel(), sub.get_as_coo_data(None))
        mats.append(jac.get_dr_do_matrix().copy())
    fast, ref = mats
    assert fast.nnz > 1000
    assert np.array_equal(fast.indices, ref.indices) and np.array_equal(fast.indptr, ref.indptr)
    assert_allclose(fast.data, ref.data, rtol=1e-15, atol=0.0)


def _random_acyclic(n, seed, density=0.05):
    """A random matrix -I + N with N strictly lower triangular in a random order of the unknowns (a DAG)."""
    import scipy.sparse as sp
    rng = np.random.default_rng(seed)
    N = sp.random(n, n, density=density, random_state=seed, format="coo")
    keep = N.row > N.col
    low = sp.coo_matrix((N.data[keep] * 4.0 - 2.0, (N.row[keep], N.col[keep])), shape=(n, n))
    perm = rng.permutation(n)
    P = sp.eye(n, format="csr")[perm]
    return sp.csc_matrix(P @ (low - sp.eye(n)) @ P.T)


@pytest.mark.parametrize("trans", ["N", "T"])
def test_triangular_solve_of_an_acyclic_matrix(trans):
    """A matrix whose graph is acyclic but not triangular in its own order: solved by substitution in a
    topological order, the same solution as a partial-pivoting LU to round-off, forward and transposed."""
    from scipy.sparse.linalg import splu
    from mdo_ascent.drivers.linear import TriangularSolve
    A = _random_acyclic(300, 1)
    cols = np.repeat(np.arange(300), np.diff(A.indptr))
    assert np.any(A.indices < cols)                      # not triangular as it stands
    plans = {}
    tri = TriangularSolve.of(A, plans)
    assert tri is not None
    b = np.random.default_rng(2).normal(size=300)
    x = tri.solve(b, trans)
    ref = splu(A).solve(b, trans)
    assert_allclose(x, ref, rtol=1e-12, atol=1e-12 * np.max(np.abs(ref)))
    A.data *= 1.7                                        # new values, same structure: the plan is reused
    tri2 = TriangularSolve.of(A, plans)
    assert tri2._plan is tri._plan and len(plans) == 1
    assert_allclose(tri2.solve(b, trans), splu(A).solve(b, trans), rtol=1e-12, atol=1e-12 * np.max(np.abs(ref)))


@pytest.mark.parametrize("trans", ["N", "T"])
def test_solve_many_is_solve_column_by_column(trans):
    """`TriangularSolve.solve_many` (level by level, all columns at once) gives ``solve``'s solutions to
    round-off, forward and transposed, and its level blocks follow new values of the same structure."""
    from mdo_ascent.drivers.linear import TriangularSolve, level_plan
    A = _random_acyclic(400, 3)
    plans = {}
    tri = TriangularSolve.of(A, plans)
    b = np.random.default_rng(4).normal(size=(400, 7))
    ref = np.column_stack([tri.solve(b[:, j], trans) for j in range(7)])
    x = tri.solve_many(b, trans)
    assert_allclose(x, ref, rtol=1e-12, atol=1e-12 * np.max(np.abs(ref)))
    plan = level_plan(tri._level_cache)
    assert len(plan["fwd"]) >= 3                       # several levels, each block over the earlier ones only
    A.data *= -0.6
    tri2 = TriangularSolve.of(A, plans)
    assert tri2._level_cache is tri._level_cache
    ref2 = np.column_stack([tri2.solve(b[:, j], trans) for j in range(7)])
    assert_allclose(tri2.solve_many(b, trans), ref2, rtol=1e-12, atol=1e-12 * np.max(np.abs(ref2)))


@pytest.mark.parametrize("trans", ["N", "T"])
def test_solve_seeds_is_solve_of_unit_seeds(trans):
    """`TriangularSolve.solve_seeds` (the unit seeds of a total Jacobian, a few columns at a time) gives the
    chosen rows of ``solve``'s solutions of ``val_j e_(pos_j)``, forward and transposed, whatever the chunk."""
    from mdo_ascent.drivers.linear import TriangularSolve
    A = _random_acyclic(400, 3)
    tri = TriangularSolve.of(A, {})
    rng = np.random.default_rng(5)
    pos, val = rng.choice(400, 9, replace=False), rng.choice([-1.0, 1.0, 2.5], 9)
    rows = rng.choice(400, 30, replace=False)
    b = np.zeros((400, 9))
    b[pos, np.arange(9)] = val
    ref = np.column_stack([tri.solve(b[:, j], trans) for j in range(9)])[rows]
    for chunk in (4, 128):
        assert_allclose(tri.solve_seeds(pos, val, rows, trans, chunk=chunk), ref, rtol=1e-12,
                        atol=1e-12 * np.max(np.abs(ref)))


def test_triangular_solve_refuses_a_cycle_and_a_zero_diagonal():
    from scipy.sparse import csc_matrix
    from mdo_ascent.drivers.linear import TriangularSolve
    cycle = csc_matrix(np.array([[-1.0, 2.0, 0.0], [0.0, -1.0, 3.0], [1.0, 0.0, -1.0]]))
    assert TriangularSolve.of(cycle, {}) is None
    zero = csc_matrix(np.array([[-1.0, 0.0], [2.0, 0.0]]))
    zero.eliminate_zeros()
    assert TriangularSolve.of(zero, {}) is None


def test_the_ascent_model_is_solved_by_substitution():
    """The trajectory model is acyclic: the solver factors nothing (a TriangularSolve), and its totals equal
    those of the natural-order LU (option triangular=False) to round-off."""
    from mdo_ascent.drivers.linear import TriangularSolve
    m = load_mission(ROOT / "problems" / "seed_two_stage.toml")
    out = []
    for tri in (True, False):
        solver = FeedForwardDirectSolver(triangular=tri)
        prob, J = _totals(m, solver, f"t_ffds_tri_{tri}")
        assert isinstance(solver._lu, TriangularSolve) == tri and solver.fallbacks == 0
        out.append(J)
    assert np.count_nonzero(out[0]) > 1000
    assert_allclose(out[0], out[1], rtol=1e-10, atol=1e-13 * np.max(np.abs(out[1])))
