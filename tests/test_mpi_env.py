"""Outside an MPI launch the package never starts MPI, even with mpi4py installed (`trajectory.default_comm`):
an ``om.Problem`` without a communicator imports mpi4py, which starts MPI, and `plots.render.fork_safe` then
(rightly) refuses to fork, so the figures and the dropped stages of a CLI run ran one after the other."""
import importlib.util
import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]

CODE = """
import json, sys
from mdo_ascent.mission import load_mission
from mdo_ascent import reentry, trajectory as T
from mdo_ascent.plots import render
m = load_mission(sys.argv[1])
prob = T.build_problem(m, num_segments=2)
sim = T._ODEEval(m, T.plan_phases(m)[0], None, None, name="sim_check")
entry = reentry.build_problem(load_mission(sys.argv[2]), num_segments=2)
print(json.dumps({"mpi_imported": "mpi4py.MPI" in sys.modules, "fork_safe": render.fork_safe(),
                  "sizes": [p.comm.size for p in (prob, sim.p, entry)]}))
"""


def test_no_mpi_started_outside_a_launch():
    """A fresh interpreter builds an ascent problem, the simulation's one-node model and a reentry problem:
    mpi4py is not imported, every problem has one process, and the process may fork. Needs mpi4py (the `mpi`
    extra) to mean anything: skipped without it, failed instead under CI=true."""
    if importlib.util.find_spec("mpi4py") is None:
        msg = "needs mpi4py: pip install -e '.[mpi]'"
        if os.environ.get("CI", "").strip().lower() in ("1", "true", "yes"):
            pytest.fail(f"CI=true: {msg}")
        pytest.skip(msg)
    env = {k: v for k, v in os.environ.items()
           if not k.startswith(("PMI_", "PMIX_", "OMPI_", "MPI_", "HYDRA_", "OPENMDAO_USE_MPI"))}
    out = subprocess.run([sys.executable, "-c", CODE, str(ROOT / "problems" / "seed_two_stage.toml"),
                          str(ROOT / "problems" / "shuttle_reentry.toml")],
                         capture_output=True, text=True, env=env, cwd=ROOT, timeout=300)
    assert out.returncode == 0, out.stderr[-2000:]
    rec = json.loads(out.stdout.strip().splitlines()[-1])
    assert rec == {"mpi_imported": False, "fork_safe": True, "sizes": [1, 1, 1]}
