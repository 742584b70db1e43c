"""The figure server (`mdo_ascent.figure_server`): a process forked when `mdo-ascent run` starts a single solve,
which imports the plotting modules and draws the figures, so the command's own process never imports them."""
import importlib.util
import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

from mdo_ascent import figure_server, forked, plots
from tests.test_results import synthetic_solution

ROOT = Path(__file__).resolve().parents[1]

pytestmark = pytest.mark.skipif(not sys.platform.startswith("linux"),
                                reason="the figure server forks (Linux only: forked.fork_safe)")


@pytest.fixture
def server(monkeypatch):
    """A server, whatever an earlier test's om.Problem did to MPI (forked.fork_safe) or the cores."""
    monkeypatch.setattr(figure_server, "fork_safe", lambda: True)
    monkeypatch.setattr(figure_server, "default_workers", lambda: 2)
    srv = figure_server.FigureServer.start()
    yield srv
    srv.close()


def _bytes(paths):
    return [(Path(p).name, Path(p).read_bytes()) for p in paths]


def test_served_figures_are_plot_alls(tmp_path, server):
    """The early figures, then the rest after the 'simulation' (here: dropped-stage records added, which the
    ground track shows): the same files, byte for byte and in the same order, as `plots.plot_all` draws here."""
    sol = synthetic_solution()
    job = server.figures(sol)
    sol.extra["dropped_stages"] = [{"name": "stage1", "impact_lat_deg": 0.5, "impact_lon_deg": 3.0}]
    with job:
        served = job.write_plots(sol, tmp_path / "served")
    assert not job.directory.exists()
    here = plots.plot_all(sol, tmp_path / "here", workers=1)
    assert len(served) >= 8 and _bytes(served) == _bytes(here)
    assert server._proc.is_alive()          # until closed


def test_a_dead_server_leaves_the_figures_to_this_process(tmp_path, server):
    sol = synthetic_solution()
    with server.figures(sol) as job:
        server._proc.kill()
        server._proc.join()
        served = job.write_plots(sol, tmp_path / "served")
    assert _bytes(served) == _bytes(plots.plot_all(sol, tmp_path / "here", workers=1))
    assert not job.directory.exists()


def test_a_figure_that_fails_in_the_server_raises_here(tmp_path, monkeypatch):
    """A drawing error in the server: this process draws every figure itself, so the error is raised here with
    its own traceback; no file of the server is left."""
    def broken(solution, path):
        raise RuntimeError("no ink")
    monkeypatch.setattr(plots, "FIGURES", ((broken, "altitude.png", ("h",)),) + plots.FIGURES[1:])
    monkeypatch.setattr(figure_server, "fork_safe", lambda: True)
    monkeypatch.setattr(figure_server, "default_workers", lambda: 2)
    srv = figure_server.FigureServer.start()           # forked after the patch: the server has it too
    try:
        sol = synthetic_solution()
        with srv.figures(sol) as job:
            with pytest.raises(RuntimeError, match="no ink"):
                job.write_plots(sol, tmp_path / "plots")
        assert not job.directory.exists() and srv._proc.is_alive()
    finally:
        srv.close()
    assert srv._proc is None


def test_files_the_server_lost_are_drawn_here(tmp_path, server):
    """A reply naming a file that is not there (its folder emptied meanwhile): every figure is drawn here."""
    import shutil
    sol = synthetic_solution()
    with server.figures(sol) as job:
        assert server.send(("final", sol)) and server.receive()[0] == "done"      # the early figures are in
        shutil.rmtree(job.directory)
        job.directory.mkdir()
        served = job.write_plots(sol, tmp_path / "served")
    assert _bytes(served) == _bytes(plots.plot_all(sol, tmp_path / "here", workers=1))
    assert not job.directory.exists()


def test_no_server_where_it_would_overlap_nothing(monkeypatch):
    monkeypatch.setattr(figure_server, "fork_safe", lambda: True)
    monkeypatch.setattr(figure_server, "default_workers", lambda: 1)
    assert figure_server.FigureServer.start() is None
    monkeypatch.setattr(figure_server, "fork_safe", lambda: False)
    monkeypatch.setattr(figure_server, "default_workers", lambda: 2)
    assert figure_server.FigureServer.start() is None


CLI_RUN = r"""
import json, sys
from mdo_ascent.cli import main
code = main(["run", sys.argv[1], "--out", sys.argv[2], "-q", "--segments", "3"])
print("RESULT " + json.dumps({"code": code, "plots": "mdo_ascent.plots" in sys.modules,
                               "pyplot": "matplotlib.pyplot" in sys.modules,
                               "matplotlib": "matplotlib" in sys.modules,
                               "modopt driver": "openmdao.drivers.modopt_driver" in sys.modules}))
"""


@pytest.mark.skipif(not forked.fork_safe() or forked.default_workers() < 2,
                    reason="one core or no fork here: the command draws the figures itself")
def test_a_single_solve_never_imports_the_plotting_code(tmp_path):
    """`mdo-ascent run` of Delta III (3 segments) in a fresh process without ``MPLBACKEND``, as from a shell:
    every figure written, n2.html too, and the command's process never imported `mdo_ascent.plots` nor
    matplotlib's pyplot (no report plugin loaded, `cli._no_report_plugins`; no backend to resolve,
    `cli._headless_matplotlib`); where modOpt is not installed, not even matplotlib
    (`cli._modopt_driver_without_matplotlib`), though OpenMDAO's modopt driver module was imported."""
    out = tmp_path / "d3"
    env = {k: v for k, v in os.environ.items() if k != "MPLBACKEND"}
    proc = subprocess.run([sys.executable, "-c", CLI_RUN, str(ROOT / "problems" / "delta3_gto.toml"), str(out)],
                          cwd=ROOT, capture_output=True, text=True, timeout=300, env=env)
    line = [s for s in proc.stdout.splitlines() if s.startswith("RESULT ")]
    assert line, proc.stderr[-3000:]
    rec = json.loads(line[0][len("RESULT "):])
    summary = json.loads((out / "summary.json").read_text())
    no_modopt = importlib.util.find_spec("modopt") is None
    assert rec == {"code": 0 if summary["converged"] else 1, "plots": False, "pyplot": False,
                   "matplotlib": not no_modopt, "modopt driver": True}
    assert sorted(Path(p).name for p in summary["files"]["plots"]) == sorted(p.name for p in (out / "plots").iterdir())
    assert len(summary["files"]["plots"]) == 11 and summary["files"]["n2"] == "n2.html"


ORPHAN = r"""
import os, signal, sys
from mdo_ascent import figure_server
figure_server.fork_safe = lambda: True
figure_server.default_workers = lambda: 2
srv = figure_server.FigureServer.start()
with open(sys.argv[1], "w") as f:
    f.write(str(srv._proc.pid))
os.kill(os.getpid(), signal.SIGKILL)
"""


def test_the_server_ends_when_the_command_is_killed(tmp_path):
    """A command killed outright (SIGKILL: no handler, no close) leaves no server behind: the server's pipe ends
    (the server does not keep the command's end open) and it exits."""
    import time
    where = tmp_path / "pid"
    proc = subprocess.run([sys.executable, "-c", ORPHAN, str(where)], cwd=ROOT, stdout=subprocess.DEVNULL,
                          stderr=subprocess.DEVNULL, timeout=120)
    assert proc.returncode == -9
    pid = int(where.read_text())
    deadline = time.monotonic() + 30.0
    while time.monotonic() < deadline:
        try:
            os.kill(pid, 0)
        except ProcessLookupError:
            break
        time.sleep(0.2)
    else:
        os.kill(pid, 9)
        pytest.fail("the figure server outlived the command")


HIDDEN_MATPLOTLIB = r"""
import json, sys
from mdo_ascent import cli
cli._modopt_driver_without_matplotlib()
import openmdao.api as om
import openmdao.drivers.modopt_driver as md
rec = {"matplotlib after openmdao.api": "matplotlib" in sys.modules, "modopt": md.mo is None,
       "finder left": any(isinstance(f, cli._HiddenMatplotlib) for f in sys.meta_path)}
import matplotlib
from matplotlib.figure import Figure
rec["matplotlib later"] = matplotlib.__name__ == "matplotlib" and Figure is not None
print("RESULT " + json.dumps(rec))
"""


@pytest.mark.skipif(importlib.util.find_spec("modopt") is not None, reason="modOpt installed: nothing is hidden")
def test_openmdao_api_imported_without_matplotlib_where_modopt_is_missing():
    """`cli._modopt_driver_without_matplotlib`: ``openmdao.api`` no longer imports matplotlib for its modOpt
    driver when modOpt is missing; that driver module still finds modOpt missing (``mo`` None, as it always
    did), the finder is gone once used, and matplotlib imports normally afterwards."""
    env = {k: v for k, v in os.environ.items() if k != "MPLBACKEND"}
    proc = subprocess.run([sys.executable, "-c", HIDDEN_MATPLOTLIB], cwd=ROOT, capture_output=True, text=True,
                          timeout=120, env=env)
    line = [s for s in proc.stdout.splitlines() if s.startswith("RESULT ")]
    assert line, proc.stderr[-3000:]
    assert json.loads(line[0][len("RESULT "):]) == {"matplotlib after openmdao.api": False, "modopt": True,
                                                    "finder left": False, "matplotlib later": True}


JENN_ON_FIRST_USE = r"""
import json, sys
import numpy as np
from mdo_ascent import cli
cli._modopt_driver_without_matplotlib()
cli._jenn_on_first_use()
import smt.surrogate_models
from mdo_ascent.surrogates import AeroSurrogate, AnalyticAeroSource
AeroSurrogate.from_source(AnalyticAeroSource(), n=12, tune=False, n_start=1)
rec = {"matplotlib": "matplotlib" in sys.modules, "jenn code": "jenn.core" in sys.modules,
       "stand-in": isinstance(sys.modules["jenn"], cli._LoadOnUse)}
import jenn
from smt.surrogate_models import GENN
x = np.linspace(0.0, 1.0, 12)[:, None]
g = GENN(print_global=False, num_iterations=2)
g.set_training_values(x, x[:, 0] ** 2)
g.train()
from jenn import NeuralNet
rec.update({"GENN trained": g.predict_values(x[:1]).shape == (1, 1), "real module": type(sys.modules["jenn"]).__name__,
            "same class": jenn.NeuralNet is NeuralNet is sys.modules["jenn"].NeuralNet})
print("RESULT " + json.dumps(rec))
"""


def test_smt_imported_and_fitted_without_jenn_which_loads_on_first_use():
    """`cli._jenn_on_first_use`: the command's ``import smt.surrogate_models`` and a Kriging fit run without
    jenn's code (no matplotlib); the first use of a jenn name (SMT's GENN training) imports the real module, which
    then is ``sys.modules["jenn"]``, and the stand-in bound earlier sees its names."""
    env = {k: v for k, v in os.environ.items() if k != "MPLBACKEND"}
    proc = subprocess.run([sys.executable, "-c", JENN_ON_FIRST_USE], cwd=ROOT, capture_output=True, text=True,
                          timeout=120, env=env)
    line = [s for s in proc.stdout.splitlines() if s.startswith("RESULT ")]
    assert line, proc.stderr[-3000:]
    assert json.loads(line[0][len("RESULT "):]) == {
        "matplotlib": importlib.util.find_spec("modopt") is not None, "jenn code": False, "stand-in": True,
        "GENN trained": True, "real module": "module", "same class": True}
