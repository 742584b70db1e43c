"""The solver packages' layout (issue #16): `import mdo_ascent` stays light, the lazy names are the
trajectory's, and no module of trajectory/, adaptive/ or reentry/ needs another imported first (the dropped <->
trajectory cycle is gone). The 500-line rule for every module is in test_structure.py."""
import subprocess
import sys
from pathlib import Path

import pytest

PKG = Path(__file__).resolve().parents[1] / "mdo_ascent"
LAZY = ("build_problem", "solve", "set_initial_guess", "extract_solution", "final_mass_source", "sizing_inputs")


def _fresh(code):
    subprocess.run([sys.executable, "-W", "ignore", "-c", code], check=True, timeout=300)


def test_import_mdo_ascent_imports_no_dymos_and_no_trajectory():
    _fresh("import sys, mdo_ascent\n"
           "assert 'dymos' not in sys.modules and 'mdo_ascent.trajectory' not in sys.modules, 'not light'")


def test_a_problem_without_surrogates_imports_none():
    """A mission without Kriging surfaces builds its problem without importing the surrogates (SMT and
    scikit-learn: 0.85 s of Delta III's run; `mpi_env.mpi_launch` is asked without them)."""
    root = PKG.parent
    _fresh("import sys\n"
           "from mdo_ascent import trajectory as T\n"
           "from mdo_ascent.mission import load_mission\n"
           f"m = load_mission({str(root / 'problems' / 'delta3_gto.toml')!r})\n"
           "T.build_problem(m, num_segments=2, name='light').final_setup()\n"
           "assert 'mdo_ascent.surrogates' not in sys.modules and 'smt' not in sys.modules, 'surrogates imported'")


def test_the_lazy_names_are_the_trajectory_packages():
    import mdo_ascent
    from mdo_ascent import trajectory
    for name in LAZY:
        assert getattr(mdo_ascent, name) is getattr(trajectory, name)
    assert mdo_ascent.AscentODE is trajectory.AscentODE


@pytest.mark.parametrize("module", ["mdo_ascent.dropped", "mdo_ascent.trajectory.dropped",
                                    "mdo_ascent.adaptive.ladder", "mdo_ascent.reentry.run"])
def test_a_module_imports_first_in_a_fresh_process(module):
    _fresh(f"import {module}")
