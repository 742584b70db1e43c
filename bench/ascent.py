"""Ascent benchmarks: Delta III (published 7529.712 kg) and the seed two-stage vehicle.

Run from the repository root:  python bench/ascent.py [delta3] [seed] [--grids 5,10] [--study 5,10,20]

For each case:
1. the solve on the grid sequence (default: the mission file's ``grid.num_segments`` + ``grid.refine``;
   ``--grids`` overrides), as ``mdo-ascent run`` does it: final mass, IPOPT iterations, wall time split into
   build/setup (problem build + set-up + guess), coloring (total sparsity + coloring, inside the driver),
   IPOPT solve, and the explicit simulation; the simulation's terminal error and its verdict;
2. with ``--study``: the grid-refinement study, each grid warm started from the previous one: final mass,
   iterations, seconds and explicit-simulation error per grid (convergence in grid refinement).

Not part of the default test run. The machine is shared: timings vary by up to 2x between runs.
"""
import argparse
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


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("cases", nargs="*", default=["delta3", "seed"])
    ap.add_argument("--grids", default=None, help="segments per phase, comma separated (default: the file's)")
    ap.add_argument("--study", default=None, help="grid-refinement study, e.g. 5,10,20")
    args = ap.parse_args(argv)
    for case in args.cases:
        run_case(case, [int(x) for x in args.grids.split(",")] if args.grids else None)
        if args.study:
            study(case, [int(x) for x in args.study.split(",")])


if __name__ == "__main__":
    main()
