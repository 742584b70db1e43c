"""The explicit simulation and the dropped-stage propagation: SciPy integrators and tolerances on one answer.

Run from the repository root:
    python bench/simulate.py [delta3|seed] [--solution FILE] [--save FILE]

The case is solved once (Delta III: `trajectory.solve`, seconds; seed: the fidelity ladder, about half a
minute) or loaded from ``--solution FILE`` (the pickle ``bench/postproc.py --save`` or ``--save`` here writes).
Then, on that answer and with the physics of the level that produced it, for every (method, rtol) below:

* `trajectory.simulate_solution`: right-hand sides, CPU seconds, the terminal position and velocity errors
  against the collocation, and how far those errors are from the reference integration's (DOP853 at 1e-12);
* `trajectory.dropped.dropped_stages`: right-hand sides, CPU seconds, and how far each body's impact point is
  from the reference's, in metres.

The defaults in the package are marked (`simulate.SIMULATION_METHOD` / `SIMULATION_RTOL`,
`dropped.METHOD` / `RTOL`). Right-hand-side counts are deterministic; the seconds are one run each.
"""
import argparse
import math
import pickle
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
SETTINGS = (("DOP853", 1e-12), ("DOP853", 1e-9), ("DOP853", 1e-8), ("DOP853", 1e-7), ("DOP853", 1e-6),
            ("RK45", 1e-9), ("RK45", 1e-8), ("RK45", 1e-7), ("RK45", 1e-6))


def solved(case, solution=None, save=None):
    """{'solution', 'mission'} of the case (solved here, or the pickle `solution`)."""
    if solution:
        with open(solution, "rb") as f:
            return pickle.load(f)
    sys.path.insert(0, str(ROOT / "bench"))
    from postproc import solve
    out = solve(case)
    if save:
        with open(save, "wb") as f:
            pickle.dump(out, f)
    return out


def physics(saved):
    """(mission of the answer's level, aero factory, wind) the answer was solved with."""
    sol, mission = saved["solution"], saved["mission"]
    ladder = sol.figure_data
    if ladder is None:
        return mission, None, None
    from mdo_ascent.adaptive import kriging_aero_factory, level_mission
    level = ladder.levels[-1].level
    return (level_mission(mission, level), kriging_aero_factory(ladder.surrogate) if level.aero == "kriging" else None,
            ladder.wind if level.wind else None)


def counting(fn):
    """solve_ivp that adds each call's nfev to fn.nfev."""
    def wrapped(*args, **kwargs):
        res = fn(*args, **kwargs)
        wrapped.nfev += res.nfev
        return res
    wrapped.nfev = 0
    return wrapped


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("case", nargs="?", default="delta3", choices=("delta3", "seed"))
    ap.add_argument("--solution", metavar="FILE", help="a saved answer (bench/postproc.py --save) instead of solving")
    ap.add_argument("--save", metavar="FILE", help="keep the solved answer in FILE")
    args = ap.parse_args()
    import scipy.integrate
    from threadpoolctl import threadpool_limits

    from mdo_ascent.trajectory import dropped, simulate
    saved = solved(args.case, args.solution, args.save)
    sol = saved["solution"]
    mission, aero, wind = physics(saved)
    threadpool_limits(limits=1, user_api="blas")            # as the CLI
    real = scipy.integrate.solve_ivp
    sim_default = (simulate.SIMULATION_METHOD, simulate.SIMULATION_RTOL)
    drop_default = (dropped.METHOD, dropped.RTOL)
    ref_sim = ref_drop = None
    print(f"{args.case}: final mass {sol.final_mass:.3f} kg; simulation (S) and dropped stages (D); * the default")
    print("  method  rtol    | S rhs  S cpu s  S pos err m  dev m    S vel err m/s | D rhs  D cpu s  impacts moved m")
    try:
        for method, rtol in SETTINGS:
            simulate.SIMULATION_METHOD, dropped.METHOD, dropped.RTOL = method, method, rtol
            t = time.process_time()
            s = simulate.simulate_solution(mission, sol, aero_factory=aero, wind=wind, rtol=rtol)
            t_s = time.process_time() - t
            scipy.integrate.solve_ivp = counting(real)
            t = time.process_time()
            d = dropped.dropped_stages(mission, sol, aero_factory=aero, wind=wind)
            t_d, n_d = time.process_time() - t, scipy.integrate.solve_ivp.nfev
            scipy.integrate.solve_ivp = real
            if ref_sim is None:
                ref_sim, ref_drop = s, d
            moved = [math.hypot((a["impact_lat_deg"] - b["impact_lat_deg"]) * 111195.0,
                                (a["impact_lon_deg"] - b["impact_lon_deg"]) * 111195.0
                                * math.cos(math.radians(b["impact_lat_deg"])))
                     for a, b in zip(d, ref_drop) if a.get("impact_lat_deg") is not None]
            mark = ("*" if (method, rtol) == sim_default else " ") + ("*" if (method, rtol) == drop_default else " ")
            print(f"{mark}{method:6s} {rtol:7.0e} | {s['nfev']:5d}  {t_s:6.2f}   {s['position_m']:10.4f}  "
                  f"{abs(s['position_m'] - ref_sim['position_m']):7.4f}  {s['velocity_m_s']:10.5f}    | "
                  f"{n_d:5d}  {t_d:6.2f}   {', '.join(f'{x:.4f}' for x in moved)}", flush=True)
    finally:
        scipy.integrate.solve_ivp = real
        simulate.SIMULATION_METHOD, simulate.SIMULATION_RTOL = sim_default
        dropped.METHOD, dropped.RTOL = drop_default


if __name__ == "__main__":
    main()
