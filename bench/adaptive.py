"""Benchmark of the seed's multi-fidelity claims (seed Secs. V-VI) on the seed two-stage case.

    python bench/adaptive.py [--segments N] [--loop-segments N] [--batch B] [--budget N] [--no-cold]
                             [--no-cold-all] [--no-cold-loop] [--no-drop] [--probe-iter N] [--presample N]
                             [--ensemble SEEDS [--configs LIST] [--ensemble-options NAMES]] [--quick]
                             [--figures DIR] [--json FILE]

Runs, on one grid (``--segments`` per phase; default 0: the mission's ``[grid]``, 10):

1. the whole ladder (levels 1-5 of problems/seed_two_stage.toml; level 5 = 50 LHS + 20 EIF samples):
   levels 1-3 stop at `adaptive.INTERMEDIATE_IPOPT` (``--no-intermediate``: the mission's settings) on
   ``--early-segments`` segments (default `adaptive.INTERMEDIATE_SEGMENTS`, 3; 0: the ``--segments``
   grid); level 4 and level 5's EIF loop run on the loop grid (``--loop-segments``, default the
   mission's ``[adaptive] loop_segments``, 6; 0: the ``--segments`` grid), then one solve on
   ``--segments`` (`adaptive.ladder_plan`); ``--no-reuse``: level 5 re-solves level 4; levels 2-4 start
   IPOPT with `adaptive.LEVEL_MU_INIT` (``--warm-mu``: trajectory.WARM_MU_INIT);
2. level-5 physics with the exact aero functions (seed eqs. 13-14: "truth"), warm started from level 4;
3. level-5 physics on a 70-sample LHS surface (same seed), and on the initial 50-LHS surface (unless
   level 4 already is that solve on this grid), warm started from level 4;
4. level 5 cold: level-5 physics (50 LHS + 20 EIF) from the automatic guess, everything on
   ``--segments`` (the baseline of the issue's target), and level 5 cold with the ladder's coarse EIF
   loop (``--no-cold-loop`` skips that one, ``--no-cold`` both).

and prints two tables: the final-mass error of each surface against the truth (target of the seed:
EIF error at most one third of the 70-LHS error), and the ladder's wall time and NLP iterations against
the cold runs (target: no slower than the second, the cold run with the same coarse loop;
bench/ladder_variants.py shows where the cold start does not converge). ``--no-cold-all`` skips the first.

The ladder runs with `run_ladder`'s defaults: level 4 probed first from the automatic guess (at most
``--probe-iter`` iterations, `adaptive.PROBE_MAX_ITER`), levels 1-3 skipped when it converges
(``--no-drop``: every level runs); ``--presample N``: N EIF samples on each of levels 1-3's optima when
they run (`adaptive.PRESAMPLE`, 0).

``--ensemble SEEDS`` replaces the tables by an ensemble over perturbed automatic guesses
(`guess.perturbed_automatic_guess`, 0: unperturbed): for each seed the runs of ``--configs`` one after
the other, each config first in turn (ladder: as above; full: every level, no presample; presample: every
level, ``--presample`` or 2 per level; cold-loop; cold; each but cold also as NAME-final-as-loop, without the
final solve's own IPOPT options, `adaptive.final.FINAL_IPOPT`), each with each IPOPT option set of
``--ensemble-options`` (bench/ascent.py's ENSEMBLE_OPTIONS, added to the mission's; CONFIG/OPTIONS), the truth
once, then medians of wall time, CPU time (the forked child's
included), iterations and final-mass error, the per-seed wall ratios against cold-loop and the per-seed ratios
of each option set against the first and of each run against its NAME-final-as-loop twin. Iteration counts are reproducible for a given
seed and code; on a loaded machine wall times are not (run the configs interleaved, compare medians). ``--quick`` uses untuned kernels, a 3-sample budget and max_iter 60 (a smoke run of the code paths;
its solves do not converge and its figures mean nothing). BLAS is limited to
one thread (see adaptive.blas_threads).
"""
import os

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")     # before NumPy: the Kriging solves are tiny

import argparse                                         # noqa: E402
import copy                                             # noqa: E402
import dataclasses                                      # noqa: E402
import json                                             # noqa: E402
import resource                                         # noqa: E402
import time                                             # noqa: E402
from pathlib import Path                                # noqa: E402

from mdo_ascent import adaptive as A                    # noqa: E402
from mdo_ascent import trajectory as T                  # noqa: E402
from mdo_ascent.mission import load_mission             # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
SEED = ROOT / "problems" / "seed_two_stage.toml"


def cpu_time():
    """CPU seconds of this process and of its finished children (forked helpers)."""
    ch = resource.getrusage(resource.RUSAGE_CHILDREN)
    return time.process_time() + ch.ru_utime + ch.ru_stime


def say(msg):
    print(f"  {msg}", flush=True)


def solve_level(mission, level, *, nseg, surrogate=None, guess=None, wind=None, name):
    """One level's physics on one problem; returns (Solution, seconds incl. build)."""
    lm = A.level_mission(mission, level)
    factory = A.kriging_aero_factory(surrogate) if level.aero == "kriging" else None
    t0 = time.perf_counter()
    prob = A.build_level_problem(lm, num_segments=nseg, aero_factory=factory, wind=wind if level.wind else None,
                                 guess=guess, name=name)
    ok, it, msg, secs = T.run_problem(prob)
    sol = T.extract_solution(prob, lm, converged=ok, nlp_iterations=it, wall_time=secs, message=msg)
    prob.cleanup()
    return sol, time.perf_counter() - t0


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--segments", type=int, default=0,
                    help="segments per phase of level 5, truth, 70 LHS, 50 LHS and cold (0: the mission's grid, 10)")
    ap.add_argument("--loop-segments", type=int, default=None,
                    help="segments per phase of the ladder's EIF loop (run_ladder loop_segments; default: the "
                         "mission's [adaptive] loop_segments, 6; 0: the level's grid)")
    ap.add_argument("--budget", type=int, default=None, help="adaptive budget (default: mission, 20)")
    ap.add_argument("--batch", type=int, default=None, help="samples per adaptive iteration (default: mission)")
    ap.add_argument("--max-iter", type=int, default=None, help="IPOPT max_iter (default: mission)")
    ap.add_argument("--ipopt", default=None, help="JSON of IPOPT options added to the mission's optimizer.options")
    ap.add_argument("--no-cold", action="store_true", help="skip the cold level-5 runs")
    ap.add_argument("--no-cold-all", action="store_true",
                    help="skip the first cold run (level 5 alone, everything on its grid)")
    ap.add_argument("--no-cold-loop", action="store_true",
                    help="skip the second cold run (level 5 alone with the ladder's coarse EIF loop)")
    ap.add_argument("--no-reuse", action="store_true",
                    help="level 5 builds and re-solves its own problem (run_ladder reuse=False)")
    ap.add_argument("--no-intermediate", action="store_true",
                    help="levels 1-3 with the mission's IPOPT options (no adaptive.INTERMEDIATE_IPOPT)")
    ap.add_argument("--early-segments", type=int, default=A.INTERMEDIATE_SEGMENTS,
                    help="segments per phase of the intermediate levels 1-3 (run_ladder intermediate_segments, "
                         f"default {A.INTERMEDIATE_SEGMENTS}; 0: the --segments grid)")
    ap.add_argument("--warm-mu", action="store_true",
                    help="levels 2-4 with trajectory.WARM_MU_INIT (run_ladder level_mu_init=None) instead of "
                         "adaptive.LEVEL_MU_INIT")
    ap.add_argument("--quick", action="store_true",
                    help="untuned kernels, budget 3, max_iter 60 (a smoke run of the code paths: its figures "
                         "mean nothing)")
    ap.add_argument("--no-drop", action="store_true",
                    help="every level runs (run_ladder drop_levels=False: no probe of the top level)")
    ap.add_argument("--probe-iter", type=int, default=A.PROBE_MAX_ITER,
                    help=f"iteration cap of the probe (run_ladder probe_max_iter, default {A.PROBE_MAX_ITER})")
    ap.add_argument("--presample", type=int, default=A.PRESAMPLE,
                    help=f"EIF samples per cheaper level, no re-solve (run_ladder presample, default {A.PRESAMPLE})")
    ap.add_argument("--warm-multipliers", action="store_true",
                    help="the EIF re-solves start IPOPT from the previous optimum's multipliers "
                         "(adaptive.sampling.WARM_MULTIPLIERS; default off)")
    ap.add_argument("--ensemble", default=None, metavar="SEEDS",
                    help="instead of the tables: for each perturbation seed (comma-separated, 0: unperturbed; "
                         "guess.perturbed_automatic_guess), the runs of --configs interleaved, then medians")
    ap.add_argument("--configs", default="ladder,cold-loop",
                    help="--ensemble runs: ladder (the options above: by default the probe, the levels below it only after it "
                         "fails), full "
                         "(every level, no presample), "
                         "presample (every level, --presample or 2 per level), cold-loop, cold; NAME-final-as-loop: "
                         "NAME without the final solve's own IPOPT options (adaptive.final.FINAL_IPOPT)")
    ap.add_argument("--ensemble-options", default="default", metavar="NAMES",
                    help="--ensemble runs: each config with each of these IPOPT option sets (bench/ascent.py's "
                         "ENSEMBLE_OPTIONS, e.g. default,qamd), added to the mission's optimizer.options")
    ap.add_argument("--figures", default=None, help="also draw the ladder figures into this directory")
    ap.add_argument("--json", default=None, help="write the figures as JSON here")
    args = ap.parse_args(argv)

    mission = load_mission(SEED)
    if args.warm_multipliers:
        from mdo_ascent.adaptive import sampling
        sampling.WARM_MULTIPLIERS = True
    if args.quick:
        mission.surrogates.aero.tune = False
        mission.surrogates.wind.tune = False
        mission.adaptive.budget = 3
        mission.optimizer.max_iter = 60     # the untuned surfaces do not converge: bound the smoke run
    if args.budget is not None:
        mission.adaptive.budget = args.budget
    if args.batch is not None:
        mission.adaptive.batch = args.batch
    if args.max_iter is not None:
        mission.optimizer.max_iter = args.max_iter
    if args.ipopt:
        mission.optimizer.options.update(json.loads(args.ipopt))
    print(f"seed case, {args.segments or mission.grid.num_segments} segments per phase, optimizer {mission.optimizer.name} max_iter "
          f"{mission.optimizer.max_iter} options {mission.optimizer.options}, budget {mission.adaptive.budget} "
          f"batch {mission.adaptive.batch}", flush=True)
    nseg = args.segments or mission.grid.num_segments
    levels = mission.ladder
    top = levels[-1]
    phys5 = dataclasses.replace(top, adaptive=False)
    truth_level = dataclasses.replace(phys5, name="truth", aero="analytic")
    out = {"segments": nseg, "reuse": not args.no_reuse, "intermediate": not args.no_intermediate,
           "early_segments": args.early_segments, "budget": mission.adaptive.budget, "batch": mission.adaptive.batch,
           "optimizer_options": dict(mission.optimizer.options), "max_iter": mission.optimizer.max_iter}

    if args.ensemble:
        return ensemble(mission, args, nseg, truth_level)

    with A.blas_threads(1):
        t0 = time.perf_counter()
        source = A.aero_source(mission)
        surr50 = A.initial_surrogate(mission, source)
        t_surr = time.perf_counter() - t0
        t0 = time.perf_counter()
        wind = A.wind_model(mission)
        t_wind = time.perf_counter() - t0
        print(f"surfaces: aero {t_surr:.1f} s ({surr50.settings}), wind {t_wind:.1f} s", flush=True)
        warm_up(mission, surr50, wind)

        inter = None if args.no_intermediate else A.INTERMEDIATE_IPOPT
        early = args.early_segments or None
        plan = A.ladder_plan(mission, levels, nseg, reuse=not args.no_reuse, intermediate_segments=early,
                             loop_segments=args.loop_segments)
        grids = [p.grid if p.grid == p.final_grid else f"{p.grid}->{p.final_grid}" for p in plan]
        print(f"== ladder, levels 1-5 (segments {grids}, reuse {not args.no_reuse}, intermediate levels' "
              f"IPOPT options {inter})", flush=True)
        c_ladder = cpu_time()
        t_ladder = time.perf_counter()
        ladder = A.run_ladder(mission, num_segments=nseg, surrogate=copy.deepcopy(surr50), source=source,
                              wind=wind, progress=say, name="bench_ladder", reuse=not args.no_reuse,
                              intermediate_options=inter, intermediate_segments=early,
                              level_mu_init=None if args.warm_mu else A.LEVEL_MU_INIT,
                              loop_segments=args.loop_segments, drop_levels=not args.no_drop,
                              probe_max_iter=args.probe_iter, presample=args.presample)
        t_ladder = time.perf_counter() - t_ladder
        c_ladder = cpu_time() - c_ladder
        recs = ladder.solution.extra["levels"]
        lv4 = ladder.levels[-2].solution if len(ladder.levels) > 1 else ladder.levels[-1].eif_history[0].solution
        m_eif = ladder.solution.final_mass
        n_eval = sum(len(h["new_samples"]) for h in ladder.solution.extra["eif_history"])
        start = f"warm from ladder level 4 ({plan[-2].grid} segments)"

        print(f"== truth: level-5 physics, exact aero (eqs. 13-14), {start}", flush=True)
        truth, t_truth = solve_level(mission, truth_level, nseg=nseg, guess=lv4, wind=wind, name="bench_truth")
        say(f"truth: {'converged' if truth.converged else 'NOT converged'}, {truth.nlp_iterations} it, "
            f"{t_truth:.1f} s, {truth.final_mass:.3f} kg")

        print(f"== 70 LHS: level-5 physics on a 70-sample LHS surface, {start}", flush=True)
        surr70 = A.initial_surrogate(mission, A.aero_source(mission),
                                     n=mission.surrogates.aero.initial_samples + mission.adaptive.budget)
        s70, t70 = solve_level(mission, phys5, nseg=nseg, surrogate=surr70, guess=lv4, wind=wind,
                               name="bench_lhs70")
        say(f"70 LHS: {'converged' if s70.converged else 'NOT converged'}, {s70.nlp_iterations} it, "
            f"{t70:.1f} s, {s70.final_mass:.3f} kg")
        if plan[-2].grid == nseg and not plan[-2].intermediate and len(ladder.levels) > 1:
            s50, label50 = lv4, f"{surr50.n_samples} LHS (ladder level 4)"
        else:                               # level 4 was a continuation step on the loop grid
            print(f"== 50 LHS: level-5 physics on the initial surface, {start}", flush=True)
            s50, t50 = solve_level(mission, phys5, nseg=nseg, surrogate=surr50, guess=lv4, wind=wind,
                                   name="bench_lhs50")
            label50 = f"{surr50.n_samples} LHS (initial surface)"
            say(f"50 LHS: {'converged' if s50.converged else 'NOT converged'}, {s50.nlp_iterations} it, "
                f"{t50:.1f} s, {s50.final_mass:.3f} kg")

        colds, cpu_cold = [], {}
        if not args.no_cold:
            runs = [] if args.no_cold_all else [("cold level 5, all on its grid", 0)]
            if not args.no_cold_loop and plan[-1].coarse_loop:
                runs.append((f"cold level 5, EIF loop on {plan[-1].grid} seg", args.loop_segments))
            for label, loop in runs:
                print(f"== {label}: level-5 physics + EIF from the automatic guess", flush=True)
                c_cold = cpu_time()
                t_cold = time.perf_counter()
                cold = A.run_ladder(mission, levels=[len(levels)], num_segments=nseg, surrogate=copy.deepcopy(surr50),
                                    source=A.aero_source(mission), wind=wind, progress=say, name="bench_cold",
                                    loop_segments=loop)
                colds.append((label, cold, time.perf_counter() - t_cold))
                cpu_cold[label] = cpu_time() - c_cold

    m_true = truth.final_mass
    n0 = surr50.n_samples
    rows = [(f"{n0} LHS + {n_eval} EIF (ladder level 5)", m_eif, ladder.solution.converged),
            (f"{surr70.n_samples} LHS", s70.final_mass, s70.converged),
            (label50, s50.final_mass, s50.converged)]
    rows += [(f"{n0} LHS + EIF ({label})", c.solution.final_mass, c.solution.converged) for label, c, _ in colds]
    print()
    print(f"Final mass vs the exact-aero optimum ({m_true:.3f} kg, {'converged' if truth.converged else 'NOT converged'})"
          f", level-5 physics, {nseg} segments per phase")
    print(f"| {'aero surfaces':48s} | {'final mass kg':>13s} | {'error kg':>9s} | conv |")
    print(f"|{'-' * 50}|{'-' * 15}|{'-' * 11}|------|")
    for label, m, ok in rows:
        print(f"| {label:48s} | {m:13.3f} | {m - m_true:+9.3f} | {'yes' if ok else 'NO':4s} |")
    e_eif, e_70 = abs(m_eif - m_true), abs(s70.final_mass - m_true)
    ratio = e_eif / e_70 if e_70 > 0 else float("inf")
    print(f"EIF error / 70-LHS error = {ratio:.3f} (target <= 1/3: {'met' if ratio <= 1 / 3 else 'NOT met'})")
    out["mass"] = {"truth": m_true, "truth_converged": truth.converged, "eif": m_eif, "lhs70": s70.final_mass,
                   "lhs50": s50.final_mass, "error_ratio_eif_over_lhs70": ratio, "eif_samples": n_eval,
                   "cold": {label: c.solution.final_mass for label, c, _ in colds}}

    print()
    print("Ladder vs cold level 5")
    print(f"| {'run':38s} | {'seg':>6s} | {'wall s':>8s} | {'NLP it':>7s} | {'final mass kg':>13s} | conv |")
    print(f"|{'-' * 40}|--------|{'-' * 10}|{'-' * 9}|{'-' * 15}|------|")
    lad_it = sum(r["nlp_iterations"] for r in recs)

    def seg_text(r):
        return f"{r['loop_segments']}->{r['num_segments']}" if r.get("loop_segments") else str(r["num_segments"])

    for r in recs:
        if r.get("skipped"):
            print(f"|   {r['name'][:36]:36s} |      - |  skipped |       - |             - |      |")
            continue
        print(f"|   {r['name'][:36]:36s} | {seg_text(r):>6s} | {r['wall_time_s']:8.1f} | "
              f"{r['nlp_iterations']:7d} | {r['final_mass_kg']:13.3f} | {'yes' if r['converged'] else 'NO':4s} |")
    print(f"| {'ladder, levels 1-5':38s} |        | {ladder.wall_time_s:8.1f} | {lad_it:7d} | "
          f"{ladder.solution.final_mass:13.3f} | {'yes' if ladder.solution.converged else 'NO':4s} |")
    out["ladder"] = {"wall_time_s": ladder.wall_time_s, "call_wall_time_s": t_ladder, "cpu_time_s": c_ladder,
                     "nlp_iterations": lad_it,
                     "levels": recs, "converged": ladder.solution.converged, "grids": grids}
    out["cold"] = []
    for label, cold, t_cold in colds:
        (c,) = cold.solution.extra["levels"]
        print(f"| {label:38s} | {seg_text(c):>6s} | {cold.wall_time_s:8.1f} | "
              f"{c['nlp_iterations']:7d} | {c['final_mass_kg']:13.3f} | {'yes' if c['converged'] else 'NO':4s} |")
        out["cold"].append({"run": label, "wall_time_s": cold.wall_time_s, "call_wall_time_s": t_cold,
                            "cpu_time_s": cpu_cold[label],
                            "nlp_iterations": c["nlp_iterations"], "converged": c["converged"],
                            "final_mass_kg": c["final_mass_kg"]})
    for label, cold, t_cold in colds:
        (c,) = cold.solution.extra["levels"]
        ratio_w = ladder.wall_time_s / cold.wall_time_s
        print(f"ladder / {label}: wall time {ratio_w:.2f} (run_ladder calls: {t_ladder:.1f} s / {t_cold:.1f} s; "
              f"CPU {c_ladder:.1f} s / {cpu_cold[label]:.1f} s = {c_ladder / max(cpu_cold[label], 1e-9):.2f}), "
              f"NLP iterations {lad_it / max(c['nlp_iterations'], 1):.2f}"
              + (f" (target: wall time <= 1: {'met' if ratio_w <= 1 else 'NOT met'})" if "EIF loop" in label else ""))
    for r in recs:
        if r.get("skipped"):
            print(f"skipped '{r['name']}': {r['why']}")
        elif r.get("probe"):
            print(f"'{r['name']}': probe first, {r['probe']['outcome']} (in its figures: {r['probe']['nlp_iterations']} "
                  f"it, {r['probe']['wall_time_s']:.1f} s)")
    print(f"(surface fits outside these times: aero {t_surr:.1f} s, wind {t_wind:.1f} s; the ladder's time "
          "includes neither, the cold run neither; both include every build)")
    out["eif_history"] = ladder.solution.extra["eif_history"]
    if args.json:
        Path(args.json).write_text(json.dumps(out, indent=1, default=float))
    if args.figures:
        from mdo_ascent.plots import plot_all
        for p in plot_all(ladder.solution, args.figures):
            print("figure", p)
    return out


def warm_up(mission, surrogate, wind):
    """An untimed ladder of the top two levels on 2 segments, 3 iterations each, before anything is timed: the
    first solve of a process pays ~1 s of one-off costs (lazy imports, first set-up) that would otherwise fall on
    whichever run comes first (the same computation measured 1.07x when it ran first, 1.00x second)."""
    t0 = time.perf_counter()
    m = dataclasses.replace(mission, optimizer=dataclasses.replace(mission.optimizer, max_iter=3),
                            adaptive=dataclasses.replace(mission.adaptive, budget=1))
    A.run_ladder(m, levels=[len(m.ladder) - 1, len(m.ladder)], num_segments=2, surrogate=copy.deepcopy(surrogate),
                 source=A.aero_source(m), wind=wind, name="warm_up", simulate=False, loop_segments=0)
    print(f"warm-up (untimed): {time.perf_counter() - t0:.1f} s", flush=True)


def _median(xs):
    xs = sorted(xs)
    n = len(xs)
    return 0.5 * (xs[(n - 1) // 2] + xs[n // 2]) if n else float("nan")


def ensemble(mission, args, nseg, truth_level):
    """--ensemble: the runs of --configs for each perturbation seed, interleaved (seed 1: every config, then
    seed 2, ...), the truth once (exact aero, warm from the first run's answer); medians of wall time,
    iterations and final-mass error, and the per-seed ladder / cold-loop wall ratios."""
    import contextlib
    from mdo_ascent.adaptive import final as final_module
    from mdo_ascent.guess import perturbed_automatic_guess
    final_ipopt = dict(final_module.FINAL_IPOPT)

    seeds = [int(x) for x in args.ensemble.split(",")]
    configs = args.configs.split(",")
    common = dict(num_segments=nseg, intermediate_options=None if args.no_intermediate else A.INTERMEDIATE_IPOPT,
                  intermediate_segments=args.early_segments or None, loop_segments=args.loop_segments,
                  level_mu_init=None if args.warm_mu else A.LEVEL_MU_INIT, reuse=not args.no_reuse)
    kinds = {"ladder": dict(drop_levels=not args.no_drop, probe_max_iter=args.probe_iter, presample=args.presample),
             "full": dict(drop_levels=False, presample=0),
             "presample": dict(drop_levels=False, presample=args.presample or 2),
             "cold-loop": dict(levels=[len(mission.ladder)]),
             "cold": dict(levels=[len(mission.ladder)], loop_segments=0)}
    # the same runs without the final solve's own IPOPT options (adaptive.final.FINAL_IPOPT)
    kinds.update({f"{k}-final-as-loop": dict(v, final_ipopt={}) for k, v in list(kinds.items()) if k != "cold"})
    unknown = [c for c in configs if c not in kinds]
    if unknown:
        raise SystemExit(f"unknown --configs {unknown}; choose from {list(kinds)}")
    from ascent import ENSEMBLE_OPTIONS           # bench/ascent.py, beside this file
    option_sets = args.ensemble_options.split(",")
    bad = [o for o in option_sets if o not in ENSEMBLE_OPTIONS]
    if bad:
        raise SystemExit(f"unknown --ensemble-options {bad}; choose from {list(ENSEMBLE_OPTIONS)}")
    missions = {o: dataclasses.replace(mission, optimizer=dataclasses.replace(
        mission.optimizer, options=dict(mission.optimizer.options, **ENSEMBLE_OPTIONS[o]))) for o in option_sets}
    if len(option_sets) > 1:        # each config with each option set: "CONFIG/OPTIONS"
        kinds.update({f"{c}/{o}": dict(kinds[c], options=o) for c in configs for o in option_sets})
        configs = [f"{c}/{o}" for c in configs for o in option_sets]
    rows, truth = [], None
    with A.blas_threads(1):
        source = A.aero_source(mission)
        surr50 = A.initial_surrogate(mission, source)
        wind = A.wind_model(mission)
        warm_up(mission, surr50, wind)
        for i, seed in enumerate(seeds):
            for cfg in configs[i % len(configs):] + configs[:i % len(configs)]:    # each config first in turn
                kw = dict(common, **kinds[cfg])
                m_run = missions[kw.pop("options", option_sets[0])]
                final_module.FINAL_IPOPT = kw.pop("final_ipopt", final_ipopt)
                c0 = cpu_time()
                t0 = time.perf_counter()
                with perturbed_automatic_guess(seed) if seed else contextlib.nullcontext():
                    res = A.run_ladder(m_run, surrogate=copy.deepcopy(surr50), source=A.aero_source(m_run),
                                       wind=wind, name=f"ens_{cfg.replace('/', '_')}_{seed}", simulate=False, **kw)
                final_module.FINAL_IPOPT = final_ipopt
                wall = time.perf_counter() - t0
                cpu = cpu_time() - c0
                recs = res.solution.extra["levels"]
                row = {"seed": seed, "config": cfg, "wall_time_s": res.wall_time_s, "call_wall_time_s": wall,
                       "cpu_time_s": cpu,
                       "nlp_iterations": res.solution.extra["nlp_iterations_ladder"],
                       "final_mass_kg": res.solution.final_mass, "converged": res.solution.converged,
                       "skipped": [r["name"] for r in recs if r.get("skipped")],
                       "probe": [r["probe"] for r in recs if r.get("probe")],
                       "eif_samples": sum(len(h["new_samples"]) for h in res.solution.extra["eif_history"])}
                rows.append(row)
                if truth is None:
                    print(f"== truth: level-5 physics, exact aero, warm from the {cfg} answer", flush=True)
                    truth, _ = solve_level(mission, truth_level, nseg=nseg, guess=res.solution, wind=wind,
                                           name="ens_truth")
                    say(f"truth: {'converged' if truth.converged else 'NOT converged'}, {truth.final_mass:.3f} kg")
                print(f"  seed {seed} {cfg:14s}: {row['wall_time_s']:7.1f} s ({cpu:.1f} s CPU) {row['nlp_iterations']:5d} it "
                      f"{row['final_mass_kg']:.3f} kg (error {row['final_mass_kg'] - truth.final_mass:+.3f}) "
                      f"{'converged' if row['converged'] else 'NOT converged'}"
                      + (f", skipped {len(row['skipped'])} level(s)" if row["skipped"] else "")
                      + (f", failed probe {row['probe'][0]['nlp_iterations']} it" if row["probe"] else ""),
                      flush=True)
    print()
    print(f"Ensemble over seeds {seeds} ({nseg} segments; truth {truth.final_mass:.3f} kg)")
    print(f"| {'run':14s} | median wall s | median CPU s | median NLP it | median error kg | max abs error kg | "
          "converged |")
    print(f"|{'-' * 16}|---------------|--------------|---------------|-----------------|------------------|-----------|")
    summary = {}
    for cfg in configs:
        rs = [r for r in rows if r["config"] == cfg]
        err = [r["final_mass_kg"] - truth.final_mass for r in rs]
        summary[cfg] = {"median_wall_s": _median([r["wall_time_s"] for r in rs]),
                        "median_cpu_s": _median([r["cpu_time_s"] for r in rs]),
                        "median_it": _median([r["nlp_iterations"] for r in rs]), "median_error_kg": _median(err),
                        "max_abs_error_kg": max(abs(e) for e in err), "converged": sum(r["converged"] for r in rs)}
        sm = summary[cfg]
        print(f"| {cfg:14s} | {sm['median_wall_s']:13.1f} | {sm['median_cpu_s']:12.1f} | {sm['median_it']:13.0f} | {sm['median_error_kg']:+15.3f} | "
              f"{sm['max_abs_error_kg']:16.3f} | {sm['converged']:4d}/{len(rs):<4d} |")
    # per-seed ratios: every run against cold-loop (wall, CPU), each option set against the first and each run
    # against its NAME-final-as-loop twin (wall, CPU, iterations)
    timing, counts = ("wall_time_s", "cpu_time_s"), ("wall_time_s", "cpu_time_s", "nlp_iterations")
    pairs = [(c, "cold-loop", timing) for c in configs if c != "cold-loop"] if "cold-loop" in configs else []
    if len(option_sets) > 1:
        pairs += [(f"{c}/{o}", f"{c}/{option_sets[0]}", counts) for c in args.configs.split(",")
                  for o in option_sets[1:]]
    pairs += [(c, f"{c}-final-as-loop", counts) for c in configs if f"{c}-final-as-loop" in configs]
    for cfg, ref, keys in pairs:
        for key in keys:
            ratios = [r[key] / c[key] for r in rows if r["config"] == cfg
                      for c in rows if c["config"] == ref and c["seed"] == r["seed"]]
            print(f"{cfg} / {ref} {key.removesuffix('_s').replace('_', ' ')} per seed: "
                  f"{', '.join(f'{x:.2f}' for x in ratios)} (median {_median(ratios):.2f})")
    out = {"segments": nseg, "seeds": seeds, "truth": truth.final_mass, "rows": rows, "summary": summary}
    if args.json:
        Path(args.json).write_text(json.dumps(out, indent=1, default=float))
    return out


if __name__ == "__main__":
    main()
