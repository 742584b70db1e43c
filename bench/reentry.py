"""Benchmark: Betts' Space Shuttle maximum-crossrange reentry, both published cases.

    /work/venv/bin/python bench/reentry.py [--grids 20 50 100] [--only free|heat_limited] [--states spherical|eci]

Solves problems/shuttle_reentry.toml (no heating limit) and shuttle_reentry_heat_limited.toml
(q <= 70 BTU/ft^2/s) on the mesh sequence given by --grids (each grid warm started from the previous one),
and prints per grid: NLP iterations, wall time, t_f, crossrange and the relative error against
J. T. Betts, "Practical Methods for Optimal Control and Estimation Using Nonlinear Programming",
2nd ed., SIAM 2010, sec. 6.1: t_f = 2008.59 s, 34.1412 deg (free); 2198.67 s, 30.6255 deg (q <= 70).
The target on the finest grid is 0.05 % on both figures. ``--states`` picks the formulation (default: the
file's, spherical); the solver settings are the file's (IPOPT defaults: L-BFGS) or, for eci, the exact
Hessian (reentry.ECI_IPOPT_OPTIONS).
"""
import dataclasses
import argparse
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from mdo_ascent import reentry  # noqa: E402
from mdo_ascent.mission import load_reentry_mission  # noqa: E402

BETTS = {"free": ("shuttle_reentry.toml", 2008.59, 34.1412),
         "heat_limited": ("shuttle_reentry_heat_limited.toml", 2198.67, 30.6255)}
TARGET = 5e-4


def run_case(key, grids, states=None):
    fname, t_ref, cr_ref = BETTS[key]
    mission = load_reentry_mission(ROOT / "problems" / fname)
    if states is not None:
        mission = dataclasses.replace(mission, states=states)
    t0 = time.perf_counter()
    sol = reentry.solve(mission, grids=grids)
    wall = time.perf_counter() - t0
    rows = []
    for h in sol.extra["grid_history"]:
        rows.append({"case": key, "segments": h["num_segments"], "converged": h["converged"],
                     "iterations": h["iterations"], "seconds": h["seconds"], "t_f": h["final_time_s"],
                     "crossrange": h["crossrange_deg"], "err_t": h["final_time_s"] / t_ref - 1.0,
                     "err_cr": h["crossrange_deg"] / cr_ref - 1.0})
    return sol, rows, wall


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--grids", type=int, nargs="+", default=[20, 50, 100])
    ap.add_argument("--only", choices=tuple(BETTS), default=None)
    ap.add_argument("--states", choices=("spherical", "eci"), default=None)
    args = ap.parse_args(argv)
    ok = True
    for key in ([args.only] if args.only else list(BETTS)):
        sol, rows, wall = run_case(key, args.grids, args.states)
        _, t_ref, cr_ref = BETTS[key]
        print(f"{key} ({args.states or 'file'} states, Radau order 3): Betts t_f {t_ref} s, crossrange {cr_ref} deg")
        print(f"  {'seg':>4} {'conv':>5} {'iter':>5} {'time s':>8} {'t_f s':>10} {'cross deg':>10} "
              f"{'err t_f':>9} {'err cr':>9}")
        for r in rows:
            print(f"  {r['segments']:>4} {str(r['converged']):>5} {r['iterations']:>5} {r['seconds']:>8.1f} "
                  f"{r['t_f']:>10.3f} {r['crossrange']:>10.5f} {100 * r['err_t']:>8.4f}% {100 * r['err_cr']:>8.4f}%")
        q = sol.extra.get("max_heat_flux", {}).get("BTU/ft**2/s")
        print(f"  total {sol.nlp_iterations} iterations, {wall:.1f} s; max heat flux {q:.3f} BTU/ft^2/s; "
              f"downrange {sol.extra['downrange_km']:.1f} km")
        last = rows[-1]
        good = last["converged"] and abs(last["err_t"]) <= TARGET and abs(last["err_cr"]) <= TARGET
        print(f"  finest grid within {100 * TARGET:.2f} % of Betts: {'yes' if good else 'NO'}")
        ok &= good
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
