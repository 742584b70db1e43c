"""Benchmark: Betts' Space Shuttle maximum-crossrange reentry, both published cases.

    /work/venv/bin/python bench/reentry.py [--grids 20 50 100] [--only free|heat_limited] [--states spherical|eci]
                                           [--hessian limited-memory|collocation|fd-colored]
    /work/venv/bin/python bench/reentry.py --adaptive [--only free|heat_limited] [--segments 20] [--n-lhs 6]
                                           [--k-eif 4] [--seed 1] [--tune]

Solves problems/shuttle_reentry.toml (no heating limit) and shuttle_reentry_heat_limited.toml
(q <= 70 BTU/ft^2/s) on the mesh sequence given by --grids (each grid warm started from the previous one),
and prints per grid: NLP iterations, wall time, t_f, crossrange and the relative error against
J. T. Betts, "Practical Methods for Optimal Control and Estimation Using Nonlinear Programming",
2nd ed., SIAM 2010, sec. 6.1: t_f = 2008.59 s, 34.1412 deg (free); 2198.67 s, 30.6255 deg (q <= 70).
The target on the finest grid is 0.05 % on both figures. ``--states`` picks the formulation (default: the
file's, spherical); the solver settings are the file's (IPOPT defaults: L-BFGS) or, for eci, the exact
Hessian (reentry.ECI_IPOPT_OPTIONS).

``--adaptive``: the EIF loop of the ascent benchmark (bench/adaptive.py) on the reentry. C_D and C_L become
Kriging surfaces over (Mach, alpha) (`KrigingAeroComp`, untuned constant/squar_exp kernels unless
``--tune``) sampled from the shuttle's own polynomials (`reentry.polynomial_aero_source`) on the box
`reentry.aero_bounds` (0 < M < 1.05 M_entry, 0 < alpha < 45 deg). On one grid (``--segments``) it prints
the final crossrange and its error against the optimum with the exact polynomials for: N LHS samples,
N + K LHS samples (same seed), and N LHS + K EIF samples (`adaptive.adaptive_sampling`, one sample per
iteration, each re-solve on the same problem from the last optimum), and the final EIF surfaces re-solved
on a fresh problem (row marked *: separates the surfaces' effect from that of restarting IPOPT). Every
Kriging solve is warm started from the exact optimum.
"""
import dataclasses
import argparse
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from mdo_ascent import adaptive as A  # noqa: E402
from mdo_ascent import reentry  # noqa: E402
from mdo_ascent.mission import AdaptiveOptions  # noqa: E402
from mdo_ascent.surrogates import AeroSurrogate  # noqa: E402
from mdo_ascent.mission import load_reentry_mission  # noqa: E402

BETTS = {"free": ("shuttle_reentry.toml", 2008.59, 34.1412),
         "heat_limited": ("shuttle_reentry_heat_limited.toml", 2198.67, 30.6255)}
TARGET = 5e-4


def run_case(key, grids, states=None, hessian=None):
    fname, t_ref, cr_ref = BETTS[key]
    mission = load_reentry_mission(ROOT / "problems" / fname)
    if states is not None:
        mission = dataclasses.replace(mission, states=states)
    if hessian is not None:
        mission.optimizer.options["hessian"] = hessian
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


def _kriging_solve(mission, surrogate, nseg, guess, name):
    prob = reentry.build_problem(mission, num_segments=nseg, aero_factory=A.kriging_aero_factory(surrogate),
                                 name=name)
    reentry.set_initial_guess(prob, mission, guess)
    ok, it, msg, secs = reentry.run_problem(prob)
    sol = reentry.extract_solution(prob, mission, converged=ok, nlp_iterations=it, wall_time=secs, message=msg)
    prob.cleanup()
    return sol


def run_adaptive(key, nseg, n_lhs, k_eif, seed, tune):
    """The adaptive vs uniform sampling table of one case (module docstring); returns whether every solve
    converged."""
    fname, _, _ = BETTS[key]
    mission = load_reentry_mission(ROOT / "problems" / fname)
    bounds = reentry.aero_bounds(mission)
    t0 = time.perf_counter()
    exact = reentry.solve(mission, grids=[nseg], name=f"bench_reentry_exact_{key}")
    cr0 = exact.extra["crossrange_deg"]
    rows = []

    def lhs(n):
        return AeroSurrogate.from_source(reentry.polynomial_aero_source(mission), n=n, bounds=bounds, seed=seed,
                                         tune=tune)

    for label, n in ((f"{n_lhs} LHS", n_lhs), (f"{n_lhs + k_eif} LHS", n_lhs + k_eif)):
        ts = time.perf_counter()
        sur = lhs(n)
        sol = _kriging_solve(mission, sur, nseg, exact, f"bench_reentry_lhs{n}_{key}")
        rows.append((label, sur, sol, sol.nlp_iterations, time.perf_counter() - ts))
    ts = time.perf_counter()
    src = reentry.polynomial_aero_source(mission)
    sur = AeroSurrogate.from_source(src, n=n_lhs, bounds=bounds, seed=seed, tune=tune)
    prob = reentry.build_problem(mission, num_segments=nseg, aero_factory=A.kriging_aero_factory(sur),
                                 name=f"bench_reentry_eif_{key}")
    reentry.set_initial_guess(prob, mission, exact)
    sol, hist = A.adaptive_sampling(prob, mission, sur, src, options=AdaptiveOptions(budget=k_eif),
                                    progress=lambda msg: print(f"    {msg}", flush=True))
    prob.cleanup()
    label = f"{n_lhs} LHS + {sur.n_samples - n_lhs} EIF"
    rows.append((label, sur, sol, sum(h.nlp_iterations for h in hist), time.perf_counter() - ts))
    # the same final surfaces solved on a fresh problem from the exact optimum: separates the surfaces'
    # effect from that of restarting IPOPT on the loop's problem
    ts = time.perf_counter()
    fresh = _kriging_solve(mission, sur, nseg, exact, f"bench_reentry_eif_fresh_{key}")
    rows.append((label + " *", sur, fresh, fresh.nlp_iterations, time.perf_counter() - ts))
    truth = reentry.polynomial_truth(mission)
    print(f"{key}: adaptive vs uniform sampling, {nseg} segments; exact polynomials: crossrange {cr0:.5f} deg, "
          f"t_f {exact.final_time:.3f} s")
    print(f"  {'surfaces':>16} {'conv':>5} {'iter':>5} {'time s':>7} {'cross deg':>10} {'err deg':>10} "
          f"{'rel err':>9} {'path rms CD':>11} {'path rms CL':>11}")
    ok = exact.converged
    for label, s_, sol_, iters, secs in rows:
        path = A.path_eif_along(sol_, s_)
        q = A.surrogate_quality(s_, path, truth)
        err = sol_.extra["crossrange_deg"] - cr0
        print(f"  {label:>16} {str(sol_.converged):>5} {iters:>5} {secs:>7.1f} {sol_.extra['crossrange_deg']:>10.5f} "
              f"{err:>10.2e} {err / cr0:>9.2e} {q['path_rms_error_CD']:>11.2e} {q['path_rms_error_CL']:>11.2e}")
        ok &= sol_.converged
    for h in hist:
        for smp in h.new_samples:
            print(f"    EIF sample {h.iteration + 1}: M {smp['mach']:.3f}, alpha {smp['alpha_deg']:.3f} deg "
                  f"(t = {smp['time_s']:.1f} s)")
    print(f"  * the EIF surfaces re-solved on a fresh problem from the exact optimum")
    for label, _, sol_, _, _ in rows:
        print(f"  {label}: {sol_.message}")
    print(f"  stop: {hist[-1].stop}; total {time.perf_counter() - t0:.1f} s")
    return ok


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--grids", type=int, nargs="+", default=[20, 50, 100])
    ap.add_argument("--only", choices=tuple(BETTS), default=None)
    ap.add_argument("--states", choices=("spherical", "eci"), default=None)
    ap.add_argument("--hessian", choices=("limited-memory", "collocation", "fd-colored"), default=None,
                    help="the IpoptDriver Hessian (default: the file's)")
    ap.add_argument("--adaptive", action="store_true", help="the adaptive vs uniform sampling table instead")
    ap.add_argument("--segments", type=int, default=20, help="--adaptive: the grid")
    ap.add_argument("--n-lhs", type=int, default=6, help="--adaptive: initial LHS samples N")
    ap.add_argument("--k-eif", type=int, default=4, help="--adaptive: added samples K")
    ap.add_argument("--seed", type=int, default=1, help="--adaptive: LHS seed")
    ap.add_argument("--tune", action="store_true", help="--adaptive: tune the kernels by SCVR")
    args = ap.parse_args(argv)
    ok = True
    if args.adaptive:
        for key in ([args.only] if args.only else list(BETTS)):
            ok &= run_adaptive(key, args.segments, args.n_lhs, args.k_eif, args.seed, args.tune)
        return 0 if ok else 1
    for key in ([args.only] if args.only else list(BETTS)):
        sol, rows, wall = run_case(key, args.grids, args.states, args.hessian)
        _, t_ref, cr_ref = BETTS[key]
        print(f"{key} ({args.states or 'file'} states, Radau order 3, {args.hessian or 'file'} Hessian): Betts t_f {t_ref} s, crossrange {cr_ref} deg")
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
