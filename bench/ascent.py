"""Ascent benchmarks: Delta III (published 7529.712 kg) on a mesh sequence, and the seed two-stage vehicle.

Run from the repository root:  python bench/ascent.py [delta3] [seed] [--grids 10,20]
Prints, per grid, the IPOPT iterations, wall time and final mass, then the explicit-simulation terminal
error. Not part of the default test run.
"""
import argparse
import sys
import time
from pathlib import Path

from mdo_ascent import trajectory as T
from mdo_ascent.mission import load_mission

ROOT = Path(__file__).resolve().parents[1]
DELTA3_FINAL_MASS = 7529.712


def _report(sol):
    for g in sol.extra.get("grid_history", []):
        print(f"  {g['num_segments']:3d} segments: {g['iterations']:5d} iterations, {g['seconds']:7.1f} s, "
              f"final mass {g['final_mass']:.3f} kg, {'converged' if g['converged'] else 'NOT converged'}")
    print(f"  total: {sol.nlp_iterations} iterations, {sol.wall_time:.1f} s wall (incl. build and simulation)")
    print(f"  terminal: " + ", ".join(f"{k} {v:.6g}" for k, v in sol.terminal.items()))
    print(f"  simulate_terminal_error: {sol.simulate_terminal_error}")
    if sol.infeasibility:
        print(f"  infeasibility: { {k: v for k, v in sol.infeasibility.items() if k != 'details'} }")


def delta3(grids):
    m = load_mission(ROOT / "problems" / "delta3_gto.toml")
    m.constraints.vertical_liftoff = False           # the benchmark leaves u(t0) free
    t0 = time.perf_counter()
    sol = T.solve(m, grids=grids, name="bench_delta3", progress=lambda s: print("   ", s, flush=True))
    print(f"Delta III, grids {grids}: final mass {sol.final_mass:.4f} kg (published {DELTA3_FINAL_MASS}), "
          f"rel. error {abs(sol.final_mass / DELTA3_FINAL_MASS - 1):.2e}, final time {sol.final_time:.3f} s, "
          f"{time.perf_counter() - t0:.1f} s")
    _report(sol)
    return sol


def seed(grids):
    m = load_mission(ROOT / "problems" / "seed_two_stage.toml")
    t0 = time.perf_counter()
    sol = T.solve(m, grids=grids, name="bench_seed", progress=lambda s: print("   ", s, flush=True))
    t = sol.terminal
    print(f"seed two-stage, grids {grids}: final mass {sol.final_mass:.3f} kg, altitude {t['altitude_km']:.4f} km"
          f" (185), i {t['i_deg']:.5f} deg (90), e {t['e']:.2e}, {time.perf_counter() - t0:.1f} s")
    _report(sol)
    return sol


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("cases", nargs="*", default=["delta3", "seed"])
    ap.add_argument("--grids", default=None, help="segments per phase, comma separated (default 10,20 / 10)")
    args = ap.parse_args(argv)
    for case in args.cases:
        if case == "delta3":
            delta3([int(x) for x in (args.grids or "10,20").split(",")])
        elif case == "seed":
            seed([int(x) for x in (args.grids or "10").split(",")])
        else:
            sys.exit(f"unknown case {case!r}")


if __name__ == "__main__":
    main()
