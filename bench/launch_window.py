"""Launch-window benchmark: the 12 shipped soundings, serial vs N workers, warm vs cold starts.

Run from the repository root:
    python bench/launch_window.py [--segments N] [--workers 2] [--wind-model table|kriging] [--no-cold]
    (defaults: the default command's: the mission's grid, the launch-window's default wind model)

1. the planning optimum (cold, representative profile);
2. the ensemble warm started, serial (workers = 1): wall time;
3. the same with N worker processes: wall time, speed-up, and the check that the table is the same;
4. every sounding from the automatic guess (cold, N workers): iterations per sounding.
Prints one line per sounding (GO/NO-GO, warm and cold iterations, ratio) and the totals. Not part of the
test run.

Earlier sessions' figures (4 segments, wind table: serial 28.8 s, 2 workers 17.3 s, 606 warm iterations) did
not reproduce on a fresh clone (issue #17: 71.3 s, 57.1 s, 835 iterations) and are withdrawn; the default
command's measured verdicts and wall time are in docs/launch-window.md.
"""
import argparse
import math
import sys
import tempfile
import time
from pathlib import Path

from mdo_ascent import launch_window as LW
from mdo_ascent.mission import load_mission

ROOT = Path(__file__).resolve().parents[1]


def same_table(a, b, rtol=1e-6):
    """Whether two row lists agree: GO/NO-GO, convergence, iterations exactly, masses and W to rtol."""
    bad = []
    for ra, rb in zip(a, b):
        for key in ("sounding", "verdict", "converged", "start", "iterations"):
            if ra.get(key) != rb.get(key):
                bad.append(f"{ra['sounding']}: {key} {ra.get(key)} != {rb.get(key)}")
        for key in ("final_mass_kg", "payload_margin_kg", "max_q_alpha_kPa_deg", "max_W"):
            x, y = ra.get(key), rb.get(key)
            if (x is None) != (y is None) or (x is not None and not math.isclose(x, y, rel_tol=rtol, abs_tol=1e-9)):
                bad.append(f"{ra['sounding']}: {key} {x} != {y}")
    return len(a) == len(b) and not bad, bad


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--mission", default=str(ROOT / "problems" / "seed_two_stage.toml"))
    ap.add_argument("--soundings", default=str(ROOT / "problems" / "data" / "soundings"))
    ap.add_argument("--segments", type=int, default=None, help="segments per phase (default: the mission's)")
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--wind-model", choices=("kriging", "table"), default=None,
                    help="wind surfaces (default: the launch-window's default)")
    ap.add_argument("--start-method", default="spawn")
    ap.add_argument("--no-cold", action="store_true", help="skip the cold starts")
    ap.add_argument("--out", default=None, help="work directory (default: a temporary one)")
    args = ap.parse_args(argv)
    mission = load_mission(args.mission)
    work = Path(args.out or tempfile.mkdtemp(prefix="bench_lw_"))
    work.mkdir(parents=True, exist_ok=True)
    say = lambda s: print("   ", s, flush=True)           # noqa: E731
    common = dict(num_segments=args.segments, wind_model=args.wind_model, start_method=args.start_method)

    t0 = time.perf_counter()
    sol = LW.planning_optimum(LW.launch_mission(mission, args.segments), wind_model=args.wind_model, progress=say)
    LW.save_guess(work / "planning.npz", sol)
    t_plan = time.perf_counter() - t0
    planning = work / "planning.npz"

    print(f"serial (1 worker), warm:", flush=True)
    serial = LW.run_launch_window(mission, args.soundings, work / "serial", workers=1, planning=planning,
                                  resume=False, progress=say, **common)
    print(f"{args.workers} workers, warm:", flush=True)
    par = LW.run_launch_window(mission, args.soundings, work / "parallel", workers=args.workers, planning=planning,
                               resume=False, progress=say, **common)
    ok, diffs = same_table(serial.rows, par.rows)
    cold = None
    if not args.no_cold:
        print(f"{args.workers} workers, cold:", flush=True)
        cold = LW.run_launch_window(mission, args.soundings, work / "cold", workers=args.workers, planning=planning,
                                    cold=True, resume=False, progress=say, **common)

    print(f"\nplanning optimum: {sol.final_mass:.2f} kg, {sol.nlp_iterations} iterations, {t_plan:.1f} s "
          f"({args.segments or mission.grid.num_segments} segments, wind {args.wind_model or LW.DEFAULT_WIND_MODEL})")
    print(f"{'sounding':24s} {'verdict':10s} {'start':32s} {'warm it':>8s} {'cold it':>8s} {'warm/cold':>9s}  reason")
    cold_rows = {r["sounding"]: r for r in (cold.rows if cold else [])}
    w_tot = c_tot = 0
    ratios = []
    for r in serial.rows:
        c = cold_rows.get(r["sounding"])
        ci = c["iterations"] if c else None
        ratio = (r["iterations"] / ci) if ci else None
        w_tot += r["iterations"]
        c_tot += ci or 0
        if ratio is not None:
            ratios.append(ratio)
        print(f"{r['sounding']:24s} {r['verdict']:10s} {str(r.get('start'))[:32]:32s} {r['iterations']:8d} {ci if ci is not None else '-':>8} "
              f"{'-' if ratio is None else format(ratio, '.2f'):>9s}  {r['reason']}")
    print(f"total iterations: warm {w_tot}" + (f", cold {c_tot}, warm/cold {w_tot / c_tot:.2f} "
                                                 f"(target <= 0.5: {'met' if w_tot <= 0.5 * c_tot else 'NOT met'}); "
                                                 f"median per-sounding ratio {sorted(ratios)[len(ratios) // 2]:.2f}"
                                                 if c_tot else ""))
    print(f"wall time: serial {serial.wall_time:.1f} s, {args.workers} workers {par.wall_time:.1f} s, "
          f"speed-up {serial.wall_time / par.wall_time:.2f}" + (f"; cold ({args.workers} workers) {cold.wall_time:.1f} s"
                                                                if cold else ""))
    print(f"serial and parallel tables {'identical' if ok else 'DIFFER: ' + '; '.join(diffs)}")
    print(f"verdicts: {LW.summary_line(serial.rows)}")
    print(f"work directory: {work}")
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
