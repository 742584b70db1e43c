"""Suite-wide test options.

``--perturb N`` (or the environment variable ``MDO_ASCENT_TEST_PERTURB=N``), N >= 1: the whole session runs
with every automatic initial guess perturbed by 1e-7 relative noise of numpy seed N
(`guess.perturbed_automatic_guess`) and every seed the package hands to SMT (LHS designs, Kriging
multistarts) shifted by N (`seeds.offset`). IPOPT's and SMT's iterative paths then move as they would on
another CPU: a test that passes only where one path happens to land fails here. Tests assert what the code
guarantees (an optimum within a stated tolerance, a constraint met, a property, an error raised).
Subprocesses the tests start (the CLI, mpiexec) are not perturbed.

Under pytest-xdist each worker runs with one BLAS thread unless OPENBLAS_NUM_THREADS (or OMP_/MKL_) is set.
"""
import os

import pytest

ENV_PERTURB = "MDO_ASCENT_TEST_PERTURB"


def _env_default():
    value = os.environ.get(ENV_PERTURB, "").strip()
    return int(value) if value else 0


def pytest_addoption(parser):
    parser.addoption("--perturb", type=int, default=_env_default(), metavar="N",
                     help="perturb every automatic initial guess (1e-7, numpy seed N) and shift every SMT "
                          f"sampling / multistart seed by N; 0: off (default; env {ENV_PERTURB})")


# pytest-xdist (-n 2): one BLAS thread per worker process unless the environment sets a count (two workers
# of two OpenBLAS threads each would oversubscribe a 2-core machine). Set before the tests import numpy and
# SciPy (OpenBLAS reads it when it loads; the subprocesses tests start inherit it); `pytest_configure`
# limits any BLAS already loaded.
_BLAS_VARS = ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS")
_ONE_BLAS_THREAD = bool(os.environ.get("PYTEST_XDIST_WORKER")) and not any(os.environ.get(v) for v in _BLAS_VARS)
if _ONE_BLAS_THREAD:
    for _v in _BLAS_VARS:
        os.environ[_v] = "1"
_BLAS_LIMIT = []


# OpenMDAO writes a ``<problem name>_out`` folder (reports, coloring files) into its work directory, the current
# one by default: the problems the tests build themselves (``om.Problem()`` in a partials test) would leave
# ``problemN_out`` folders in the checkout. The package's own problems never use the cwd
# (`trajectory.openmdao_work_dir`, checked with this variable unset in tests/test_script_path.py).
_WORKDIR = []


def pytest_configure(config):
    if config.getoption("perturb") < 0:
        raise pytest.UsageError("--perturb N needs N >= 0")
    if not os.environ.get("OPENMDAO_WORKDIR"):
        import tempfile
        _WORKDIR.append(tempfile.TemporaryDirectory(prefix="mdo-ascent-tests-openmdao-"))
        os.environ["OPENMDAO_WORKDIR"] = _WORKDIR[0].name
    if _ONE_BLAS_THREAD:
        from threadpoolctl import threadpool_limits
        _BLAS_LIMIT.append(threadpool_limits(limits=1, user_api="blas"))


def pytest_report_header(config):
    n = config.getoption("perturb")
    return f"mdo_ascent: guesses and seeds perturbed, N = {n}" if n else None


@pytest.fixture(scope="session", autouse=True)
def _perturbed_paths(request):
    """Session-wide (so module-scoped fixtures are perturbed too): see the module docstring."""
    n = request.config.getoption("perturb")
    if not n:
        yield
        return
    from mdo_ascent import guess, seeds
    with seeds.offset(n), guess.perturbed_automatic_guess(n):
        yield
