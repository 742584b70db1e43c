"""Ascent benchmarks: Delta III (published 7529.712 kg) and the seed two-stage vehicle.

Run from the repository root:
    python bench/ascent.py [delta3] [seed] [--grids 5,10] [--study 5,10,20] [--compare 5,10] [--no-cli]
                           [--ensemble 8@5 [--ensemble-options default,qamd]] [--pair checkout|mumps|history [--against DIR] [--pairs 3]]

For each case:
0. the whole `mdo-ascent run` in a fresh process, as a user types it (wall and CPU seconds; target < 10 s);
1. the solve on the grid sequence (default: the mission file's ``grid.num_segments`` + ``grid.refine``;
   ``--grids`` overrides), as ``mdo-ascent run`` does it: final mass, IPOPT iterations, wall time split into
   build/setup (problem build + set-up + guess), coloring (total sparsity + coloring, inside the driver),
   IPOPT solve, and the explicit simulation; the simulation's terminal error and its verdict;
2. with ``--study``: the grid-refinement study, each grid warm started from the previous one: final mass,
   iterations, seconds and explicit-simulation error per grid (convergence in grid refinement);
3. with ``--compare``: the same NLP solved with OpenMDAO's stock totals path (om.DirectSolver, dense
   compute_totals) and with mdo_ascent's (FeedForwardDirectSolver, SparseTotals), in the same run: ratios;
4. with ``--ensemble N@SEG``: N solves from the automatic guess perturbed by 1e-7 (relative): the IPOPT
   iteration count is chaotic, so a setting is judged on the ensemble's mean, never on one run;
5. with ``--pair LEVER``: whole `mdo-ascent run` processes of a variant and its reference interleaved, 3 pairs
   (the per-iteration cost levers of docs/drivers.md): wall and CPU seconds, iterations, CPU per iteration, final
   value, per-pair ratios. 'checkout' compares this tree with another source tree (--against, put first on
   PYTHONPATH); 'mumps' and 'history' add IPOPT options to the mission file's [optimizer.options]. Delta III at
   load 12 on 2 cores, CPU s (reference / variant): main / this tree 20.6/19.6, 19.3/18.1, 17.2/17.4; MUMPS default / AMD
   19.8/19.8, 19.1/18.2, 17.1/17.5 (148 instead of 141 iterations); L-BFGS history 6 / 20 18.1/20.7, 17.6/19.3,
   17.7/19.6.

Not part of the default test run. The machine is shared: timings vary by up to 2x between runs.
"""
import argparse
import importlib
import sys
import time
from pathlib import Path

from mdo_ascent import trajectory as T
from mdo_ascent.mission import load_mission

ROOT = Path(__file__).resolve().parents[1]
DELTA3_FINAL_MASS = 7529.712


def _mission(case):
    if case == "delta3":
        m = load_mission(ROOT / "problems" / "delta3_gto.toml")
        m.constraints.vertical_liftoff = False           # the benchmark leaves u(t0) free (the file says so too)
        return m
    if case == "seed":
        return load_mission(ROOT / "problems" / "seed_two_stage.toml")
    sys.exit(f"unknown case {case!r}")


def _split(sol):
    """(build, coloring, ipopt, simulation) seconds of a solve."""
    hist = sol.extra.get("grid_history", [])
    build = sum(g.get("build_seconds", 0.0) for g in hist)
    color = sum(g.get("driver_timings", {}).get("coloring", 0.0) for g in hist)
    run = sum(g["seconds"] for g in hist)
    sim = sol.extra.get("simulation", {}).get("seconds", 0.0)
    return build, color, run - color, sim


def _report(case, sol, wall):
    build, color, ipopt, sim = _split(sol)
    line = f"{case}: final mass {sol.final_mass:.4f} kg"
    if case == "delta3":
        line += f" (published {DELTA3_FINAL_MASS}, rel. error {abs(sol.final_mass / DELTA3_FINAL_MASS - 1):.1e})"
    print(line + f", {sol.nlp_iterations} iterations, {'converged' if sol.converged else 'NOT converged'}")
    print(f"  wall {wall:.1f} s = build/setup {build:.1f} s + coloring {color:.1f} s + IPOPT {ipopt:.1f} s "
          f"+ simulation {sim:.1f} s (+ {wall - build - color - ipopt - sim:.1f} s other)")
    for g in sol.extra.get("grid_history", []):
        d = g.get("driver_timings", {})
        print(f"  {g['num_segments']:3d} segments: {g['iterations']:4d} iterations, build {g['build_seconds']:5.1f} s, "
              f"coloring {d.get('coloring', 0):5.1f} s, IPOPT {g['seconds'] - d.get('coloring', 0):6.1f} s "
              f"(model {d.get('model', 0):.1f} s, totals {d.get('totals', 0):.1f} s), "
              f"final mass {g['final_mass']:.4f} kg")
    t = sol.terminal
    print("  terminal: " + ", ".join(f"{k} {v:.6g}" for k, v in t.items()))
    e = sol.simulate_terminal_error
    if "position_m" in e:
        print(f"  explicit simulation: terminal error {e['position_m']:.1f} m, {e['velocity_m_s']:.3f} m/s, "
              f"{e['mass_kg']:.2e} kg -> adequate: {e['adequate']} (thresholds {e['threshold_position_m']:.0f} m, "
              f"{e['threshold_velocity_m_s']:.2f} m/s)")
    if sol.extra.get("max_W"):
        print(f"  stability criterion: max W per phase {sol.extra['max_W']}")
    if sol.infeasibility:
        print(f"  infeasibility: { {k: v for k, v in sol.infeasibility.items() if k != 'details'} }")


def run_case(case, grids=None):
    m = _mission(case)
    t0 = time.perf_counter()
    sol = T.solve(m, grids=grids, name=f"bench_{case}")
    _report(case, sol, time.perf_counter() - t0)
    return sol


def study(case, grids):
    """Grid refinement, warm started grid to grid; the simulation error on each grid."""
    m = _mission(case)
    print(f"{case}: grid refinement (warm started)")
    print("  segments  iterations  seconds  final mass [kg]  sim. error [m, m/s]  adequate")
    prev = None
    for n in grids:
        t0 = time.perf_counter()
        sol = T.solve(m, grids=[n], guess=prev, name=f"bench_{case}_study")
        e = sol.simulate_terminal_error
        print(f"  {n:8d}  {sol.nlp_iterations:10d}  {time.perf_counter() - t0:7.1f}  {sol.final_mass:15.4f}  "
              f"{e.get('position_m', float('nan')):9.1f}, {e.get('velocity_m_s', float('nan')):7.3f}  "
              f"{e.get('adequate')}", flush=True)
        prev = sol if sol.converged else prev


def stock_vs_fast(case, nseg):
    """The same NLP solved twice in this run: with OpenMDAO's stock totals path (om.DirectSolver with its
    COLAMD/partial-pivoting LU, OpenMDAO's dense compute_totals) and with mdo_ascent's (FeedForwardDirectSolver,
    SparseTotals): iterations, seconds, totals seconds per iteration, and the ratio."""
    import openmdao.api as om
    m = _mission(case)
    rows = []
    for label in ("stock", "mdo_ascent"):
        prob = T.build_problem(m, num_segments=nseg, name=f"bench_{case}_{label}")
        if label == "stock":
            prob.model.linear_solver = om.DirectSolver(assemble_jac=True)
            prob.driver.options["sparse_totals"] = False
            prob.setup()
        T.set_initial_guess(prob, m)
        ok, iters, msg, secs = T.run_problem(prob)
        tm = prob.driver.timings
        rows.append((label, ok, iters, secs, tm["totals"], tm["coloring"], prob.driver._n_jac_evals,
                     float(prob.get_val(f"{T.TRAJ}.phases.{T.plan_phases(m)[-1].pid}.timeseries.m")[-1, 0])))
        prob.cleanup()
    print(f"{case}, {nseg} segments: stock OpenMDAO totals path vs mdo_ascent's (same run)")
    print("  path         conv  iterations  solve [s]  coloring [s]  totals/eval [ms]  final mass [kg]")
    for label, ok, iters, secs, tot, col, nj, mf in rows:
        print(f"  {label:11s}  {'yes' if ok else 'NO ':4s}  {iters:10d}  {secs:9.2f}  {col:12.2f}  "
              f"{1e3 * tot / max(nj, 1):16.1f}  {mf:15.4f}")
    (_, _, i0, s0, t0, _, n0, _), (_, _, i1, s1, t1, _, n1, _) = rows
    print(f"  ratio stock/mdo_ascent: solve {s0 / s1:.2f}, totals per evaluation "
          f"{(t0 / max(n0, 1)) / (t1 / max(n1, 1)):.2f}, seconds per iteration {(s0 / max(i0, 1)) / (s1 / max(i1, 1)):.2f}")


def cli_run(case):
    """`mdo-ascent run` as a user types it (a fresh process: imports, build, coloring, IPOPT, simulation,
    plots, n2.html, results): wall and CPU seconds. The seed file runs the five-level ladder by default;
    here `--levels none` (one solve of its physics)."""
    import resource
    import shutil
    import subprocess
    import tempfile
    path = ROOT / "problems" / ("delta3_gto.toml" if case == "delta3" else "seed_two_stage.toml")
    out = Path(tempfile.mkdtemp(prefix=f"bench_cli_{case}_"))
    cmd = [sys.executable, "-m", "mdo_ascent.cli", "run", str(path), "--out", str(out / "run"), "-q"]
    if case == "seed":
        cmd += ["--levels", "none"]
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    t0 = time.perf_counter()
    proc = subprocess.run(cmd, capture_output=True, text=True)
    wall = time.perf_counter() - t0
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    line = next((ln for ln in proc.stdout.splitlines() if ln.startswith("final mass")), "")
    print(f"{case}: `{' '.join(['mdo-ascent'] + cmd[3:5])} ...`: exit {proc.returncode}, wall {wall:.1f} s, "
          f"CPU {cpu:.1f} s (target: under 10 s); {line.strip()}")
    shutil.rmtree(out, ignore_errors=True)


def _toml_value(v):
    return f'"{v}"' if isinstance(v, str) else repr(v)


def _variant_file(case, options, folder):
    """The case's mission file, with `options` appended as its [optimizer.options] table (None: the file)."""
    path = ROOT / "problems" / ("delta3_gto.toml" if case == "delta3" else
                                "shuttle_reentry.toml" if case == "reentry" else "seed_two_stage.toml")
    if not options:
        return path
    text = path.read_text()
    if "[optimizer.options]" in text:
        sys.exit(f"{path.name} has its own [optimizer.options]: merge by hand")
    out = Path(folder) / path.name
    out.write_text(text + "\n[optimizer.options]\n" + "".join(f"{k} = {_toml_value(v)}\n"
                                                             for k, v in options.items()))
    return out


def _one_cli(mission_file, out, pythonpath=None):
    """One `mdo-ascent run` process: (wall s, CPU s, final mass, iterations, converged)."""
    import json
    import os
    import resource
    import subprocess
    cmd = [sys.executable, "-m", "mdo_ascent.cli", "run", str(mission_file), "--out", str(out), "-q"]
    if "seed" in Path(mission_file).name:
        cmd += ["--levels", "none"]
    env = dict(os.environ)
    if pythonpath:
        env["PYTHONPATH"] = str(pythonpath) + os.pathsep + env.get("PYTHONPATH", "")
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    t0 = time.perf_counter()
    proc = subprocess.run(cmd, capture_output=True, text=True, env=env)
    wall = time.perf_counter() - t0
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    try:
        summ = json.loads((Path(out) / "summary.json").read_text())
    except (OSError, ValueError):
        print(proc.stdout[-2000:], proc.stderr[-2000:])
        return wall, cpu, float("nan"), 0, False
    mass = summ.get("final_mass_kg")
    if mass is None:       # reentry: the objective
        mass = summ.get("objective", float("nan"))
    return wall, cpu, float(mass), int(summ.get("nlp_iterations", 0)), bool(summ.get("converged"))


def paired(case, variants, pairs=3):
    """Whole `mdo-ascent run` processes of `case`, the variants interleaved (A B A B ...) `pairs` times: the
    machine is shared, so each variant's time is compared with its neighbour in the same pair. `variants` is a
    list of (label, pythonpath or None, IPOPT options dict or None); the first one is the reference. Prints
    wall and CPU seconds, iterations, CPU per iteration and the final value of every run, then the median of
    the per-pair CPU ratios variant/reference."""
    import shutil
    import statistics
    import tempfile
    folder = Path(tempfile.mkdtemp(prefix=f"bench_pair_{case}_"))
    files = []
    for k, (_, _, opts) in enumerate(variants):
        (folder / f"v{k}").mkdir()
        files.append(_variant_file(case, opts, folder / f"v{k}"))
    rows = {label: [] for label, _, _ in variants}
    for p in range(pairs):
        for k, (label, pypath, _) in enumerate(variants):
            r = _one_cli(files[k], folder / f"run{k}_{p}", pypath)
            rows[label].append(r)
            wall, cpu, mass, iters, ok = r
            print(f"  pair {p + 1} {label:24s} wall {wall:6.1f} s  CPU {cpu:6.1f} s  {iters:4d} it  "
                  f"{1e3 * cpu / max(iters, 1):6.1f} ms CPU/it  final {mass:.6f}{'' if ok else '  NOT converged'}",
                  flush=True)
    ref = variants[0][0]
    print(f"{case}: {pairs} interleaved pairs, medians (ratios: per pair, variant / {ref})")
    for label, _, _ in variants:
        rs = rows[label]
        cpu_ratio = statistics.median(r[1] / b[1] for r, b in zip(rs, rows[ref]))
        wall_ratio = statistics.median(r[0] / b[0] for r, b in zip(rs, rows[ref]))
        print(f"  {label:24s} wall {statistics.median(r[0] for r in rs):6.1f} s  CPU {statistics.median(r[1] for r in rs):6.1f} s"
              f"  iterations {statistics.median(r[3] for r in rs):5.0f}  CPU/it "
              f"{1e3 * statistics.median(r[1] / max(r[3], 1) for r in rs):6.1f} ms  CPU ratio {cpu_ratio:.2f}  "
              f"wall ratio {wall_ratio:.2f}  final {min(r[2] for r in rs):.6f}-{max(r[2] for r in rs):.6f}")
    shutil.rmtree(folder, ignore_errors=True)


#: IPOPT option sets `--ensemble` compares with ``--ensemble-options NAME,NAME``: the MUMPS orderings (IPOPT's
#: own choice, METIS here; AMD; QAMD) measured for issue #15's lever 1
ENSEMBLE_OPTIONS = {
    "default": {},
    "amd": {"mumps_pivot_order": 0},
    "qamd": {"mumps_pivot_order": 6},
    "ipopt-ordering": {"mumps_pivot_order": 7},     # IPOPT's own choice (METIS here), whatever the mission sets
    # L-BFGS's low-rank update by an extended augmented system instead of Sherman-Morrison (IPOPT's default)
    "lm-extended": {"limited_memory_aug_solver": "extended"},
    "lm-sherman-morrison": {"limited_memory_aug_solver": "sherman-morrison"},
    "natural-lu": {},           # the model's linear systems by the natural-order LU instead of substitution
    "per-color": {},            # one linear solve per color of the total coloring instead of solve_many
    "obj3e-6": {"acceptable_obj_change_tol": 3e-6},     # a looser 'acceptable' exit (trajectory.TRAJECTORY_IPOPT: 1e-6)
    "obj1e-5": {"acceptable_obj_change_tol": 1e-5},
    "acc3": {"acceptable_iter": 3},
    "lbfgs": {"hessian": "limited-memory"},     # IPOPT's L-BFGS
    "collocation": {"hessian": "collocation"},  # the exact Hessian from the ODEs' per-node second derivatives
    # the first barrier parameter (IPOPT's default 0.1; 1e-2 the driver's with the collocation Hessian,
    # drivers/_options.COLLOCATION_SETTINGS)
    "mu-init-1e-2": {"mu_init": 1e-2},
    "mu-init-3e-3": {"mu_init": 3e-3},
    "mu-init-1e-3": {"mu_init": 1e-3},
    "mu-init-3e-4": {"mu_init": 3e-4},
    "mu-init-1e-4": {"mu_init": 1e-4},
}
#: option sets that change a module default, not IPOPT: (module, name, value) (FeedForwardDirectSolver's
#: ``triangular``, the driver's ``batched_totals``)
ENSEMBLE_SWITCHES = {"natural-lu": ("mdo_ascent.drivers.linear", "TRIANGULAR", False),
                     "per-color": ("mdo_ascent.drivers._options", "BATCHED_TOTALS", False)}


def ensemble(case, nseg, runs, scale=1e-7, option_sets=("default",)):
    """The IPOPT iteration count is chaotic (a 1e-7 change of the guess moves it by +-30 %): compare settings
    on ensembles. `runs` solves with the automatic guess's r and v multiplied by (1 + scale N(0, 1)), seeds
    1..runs, for each IPOPT option set of `ENSEMBLE_OPTIONS` named in ``option_sets`` (the sets alternate
    seed by seed): mean, min and max iterations, CPU seconds of the solves, final-mass range, failures."""
    import numpy as np

    from mdo_ascent.guess import perturbed_automatic_guess
    rows = {name: [] for name in option_sets}
    for seed in range(1, runs + 1):
        for name in option_sets:
            m = _mission(case)
            m.optimizer.options.update(ENSEMBLE_OPTIONS[name])
            switch = ENSEMBLE_SWITCHES.get(name)
            if switch is not None:
                module = importlib.import_module(switch[0])
                before = getattr(module, switch[1])
                setattr(module, switch[1], switch[2])
            c0 = time.process_time()
            try:
                with perturbed_automatic_guess(seed, scale):
                    sol = T.solve(m, grids=[nseg], simulate=False, name=f"bench_{case}_ens")
            finally:
                if switch is not None:
                    setattr(module, switch[1], before)
            rows[name].append((sol.nlp_iterations, sol.final_mass, sol.converged, time.process_time() - c0))
            print(f"  seed {seed} {name:8s}: {sol.nlp_iterations:4d} iterations, {rows[name][-1][3]:6.2f} s CPU, "
                  f"final mass {sol.final_mass:.4f} kg{'' if sol.converged else ', NOT converged'}", flush=True)
    ref = rows[option_sets[0]]
    for name, rs in rows.items():
        it = np.array([r[0] for r in rs])
        mass = np.array([r[1] for r in rs])
        cpu = np.array([r[3] for r in rs])
        ratio = np.median([r[3] / b[3] for r, b in zip(rs, ref)])
        print(f"{case}, {nseg} segments, {runs} runs (guess x (1 + {scale:g} N(0,1))), {name} {ENSEMBLE_OPTIONS[name]}: "
              f"iterations mean {it.mean():.0f} median {np.median(it):.0f} min {it.min()} max {it.max()}; CPU s "
              f"total {cpu.sum():.1f}, per iteration {1e3 * cpu.sum() / it.sum():.1f} ms, median ratio to "
              f"{option_sets[0]} {ratio:.2f}; final mass {mass.min():.4f}-{mass.max():.4f} kg; "
              f"not converged {sum(not r[2] for r in rs)}")


#: the levers `--pair` measures: (label, source tree on PYTHONPATH or None, IPOPT options or None), reference first
PAIRED_LEVERS = {
    "checkout": lambda a: [("reference tree", a.against, None), ("this tree", None, None)],
    "mumps": lambda a: [("IPOPT's MUMPS ordering", None, None),
                        ("AMD, no permuting scaling", None, {"mumps_permuting_scaling": 0, "mumps_pivot_order": 0})],
    "history": lambda a: [("L-BFGS history 6", None, None),
                          ("L-BFGS history 20", None, {"limited_memory_max_history": 20})],
}


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("cases", nargs="*", default=["delta3", "seed"])
    ap.add_argument("--grids", default=None, help="segments per phase, comma separated (default: the file's)")
    ap.add_argument("--study", default=None, help="grid-refinement study, e.g. 5,10,20")
    ap.add_argument("--compare", default=None, help="stock-vs-mdo_ascent totals path on these grids, e.g. 5,10")
    ap.add_argument("--no-cli", action="store_true", help="skip the timed `mdo-ascent run` subprocess")
    ap.add_argument("--ensemble", default=None, metavar="N@SEG",
                    help="N perturbed solves on SEG segments (iteration statistics), e.g. 8@5")
    ap.add_argument("--ensemble-options", default="default", metavar="NAMES",
                    help="with --ensemble: IPOPT option sets compared, alternating per seed (ENSEMBLE_OPTIONS: "
                         "default, amd, qamd, natural-lu, per-color), e.g. default,qamd")
    ap.add_argument("--pair", default=None, metavar="LEVER",
                    help="interleaved whole-process runs, 3 pairs: 'mumps' (AMD ordering options vs IPOPT's own), "
                         "'history' (L-BFGS history 6 vs 20), 'checkout' (this tree vs the one in --against)")
    ap.add_argument("--against", default=None, metavar="DIR",
                    help="with --pair checkout: the source tree of the reference (e.g. a worktree of main)")
    ap.add_argument("--pairs", type=int, default=3)
    args = ap.parse_args(argv)
    if args.pair:
        for case in args.cases:
            paired(case, PAIRED_LEVERS[args.pair](args), args.pairs)
        return
    for case in args.cases:
        if not args.no_cli:
            cli_run(case)
        run_case(case, [int(x) for x in args.grids.split(",")] if args.grids else None)
        for n in ([int(x) for x in args.compare.split(",")] if args.compare else []):
            stock_vs_fast(case, n)
        if args.study:
            study(case, [int(x) for x in args.study.split(",")])
        if args.ensemble:
            runs, seg = (int(x) for x in args.ensemble.split("@"))
            ensemble(case, seg, runs, option_sets=tuple(args.ensemble_options.split(",")))


if __name__ == "__main__":
    main()
