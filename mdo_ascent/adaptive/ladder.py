"""The fidelity ladder (seed Sec. V): `run_ladder` solves the ``[[ladder]]`` levels in order, each on a new
problem warm started from the previous level's optimum (`trajectory.set_initial_guess`), the adaptive ones
with `adaptive_sampling`, and returns a `LadderResult`."""
from __future__ import annotations

import contextlib
import copy
import dataclasses
import time as _time

from .. import forked, trajectory as T
from ..checkpoint import LadderCheckpoint, failed_samples as _failed_samples
from ..surrogates.source_aero import source_aero_factory
from . import final as final_solve
from .levels import (INTERMEDIATE_IPOPT, INTERMEDIATE_SEGMENTS, LEVEL_MU_INIT, PRESAMPLE, PROBE_MAX_ITER,
                     blas_threads, build_level_problem, intermediate_settings, ladder_plan, level_mission,
                     probe_level, select_levels, stability_applied)
from .eif_path import _truth_of, path_eif_along
from .records import LadderResult, LevelResult, SkippedLevel
from .sampling import adaptive_sampling, presample as presample_on
from .sources import aero_runs_dir, aero_source, initial_surrogate, kriging_aero_factory, start_wind_model


def run_ladder(mission, *, levels=None, num_segments=None, surrogate=None, source=None, wind=None,
               guess=None, progress=None, name=None, adaptive_options=None, max_cycles=None, threads=1,
               reuse=True, intermediate_options=INTERMEDIATE_IPOPT, intermediate_segments=INTERMEDIATE_SEGMENTS,
               level_mu_init=LEVEL_MU_INIT, loop_segments=None, checkpoint=None, simulate=True,
               drop_levels=True, probe_max_iter=PROBE_MAX_ITER, presample=PRESAMPLE, before_simulation=None,
               on_surfaces=None, keep_problem=False):
    """Solve the fidelity ladder of ``mission`` (seed Sec. V), each level warm started from the previous
    level's optimum; adaptive levels run `adaptive_sampling` after their first optimum. By default
    (``drop_levels``) the top non-adaptive level is tried first from the guess, and the levels below it run
    only if that probe does not converge.

    levels: subset (1-based indices or names; default all). num_segments: overrides the levels' grids, an
    int for every level or a sequence with one entry per chosen level (mesh sequencing: coarse early
    levels, each warm start interpolated onto the next grid; None entries keep the level's own grid).
    surrogate / source / wind: reuse given objects (default: `initial_surrogate`, `aero_source`,
    `wind_model` of the mission, built once and shared by all levels). guess: warm start of the first
    level (default automatic). threads: BLAS threads during the run (`blas_threads`; None: unchanged).
    max_cycles: cap on the adaptive iterations.

    reuse (default True): an adaptive level whose NLP is that of the level before it (`same_nlp`, same
    grid) does not re-solve it: its EIF loop starts on that level's problem and optimum (the first EIF is
    evaluated there; the optimizer runs only after each batch). If that level did not converge, the adaptive
    level first re-runs the optimizer from its last iterate. reuse=False: every level solves its own problem.

    intermediate_options: IPOPT options (added to the mission's) for the levels whose optimum only serves
    as the next, different NLP's starting point (every level followed by one that is not `same_nlp`
    with it); default `INTERMEDIATE_IPOPT`, a looser ``acceptable_*`` exit: their optima are continuation
    steps, reported but only approximately converged. None or {}: the mission's options at every level.

    intermediate_segments: segments per phase of those intermediate levels (default
    `INTERMEDIATE_SEGMENTS`, 3; never more than the level's own grid; `level_grids`): they are solved on a
    coarse grid and the next level interpolates their optimum onto its grid. Ignored when
    ``num_segments`` is a per-level sequence; None or 0: every level on its own grid.

    level_mu_init: IPOPT ``mu_init`` of every level warm started from the previous level's optimum (default
    `LEVEL_MU_INIT`, IPOPT's 0.1; None: trajectory.WARM_MU_INIT as for any warm start), unless the
    mission's optimizer options set one. A user ``guess`` of the first level keeps the warm value.

    loop_segments: segments per phase of the adaptive levels' EIF loops (None: the mission's
    ``[adaptive] loop_segments``; 0: the level's own grid). A loop on a coarser grid than the level's
    (a *coarse loop*: the seed mission's 6 of 10) solves with ``intermediate_options``, the level continued
    into it too, and ends with one solve on the level's own grid from the loop's last optimum with the
    final surfaces (its record is the last of the level's ``eif_history``). `ladder_plan` says which
    level gets which grid and options.

    checkpoint: a directory (created if needed) where `checkpoint.LadderCheckpoint` keeps
    ``ladder_progress.json`` (status, the finished levels' records, the EIF history so far) and
    ``aero_samples.csv`` (every aero sample as soon as it is taken) up to date; on an exception the status
    says "failed: ..." before it propagates. None: nothing written.

    simulate (default True): the final solution's controls are integrated explicitly with the last level's
    physics and final surfaces (``simulate_terminal_error``, as `trajectory.solve` does).
    before_simulation: optional callable(Solution), called with the answer (its ``figure_data`` set) just
    before that simulation, as in `trajectory.solve` (`mdo-ascent run` starts drawing the figures there).
    on_surfaces: optional callable(stage, surrogate, initial, wind, truth) when the surface figures' data are
    final (`plots.surface_tasks`): "fitted" (the initial surfaces, wind) and "final" (the last level's loop done).
    keep_problem: park the (cleaned-up) om.Problem that produced the answer in ``solution.extra["problem"]``
    (the last level's, on the grid of its last solve), as `trajectory.solve` does: `mdo-ascent run` draws
    n2.html from it instead of building one more problem of the mission's base physics.

    drop_levels (default True: issue #18's automatic choice, docs/method.md; False: every level in order, as
    the seed's ladder does): the levels below the top one (`probe_level`: the last non-adaptive level whose
    NLP the adaptive level continues, else the last level) only give it a starting point, so the top level
    is solved first from the ladder's starting guess (``guess``, default automatic), on its own grid with its
    own options, for at most ``probe_max_iter`` iterations (`PROBE_MAX_ITER`). Converged: that solve is the
    top level's, and the levels below it are not needed. Not converged: the levels below it run and the top
    level is solved again warm from them, as with drop_levels=False; the probe's iterations and time are
    counted in the top level's record (its ``probe`` entry says how much). No probe when a level below the top
    is adaptive, with a driver without IPOPT options, or for one level. The answer depends only on whether
    the probe converged, never on timing or on the machine.

    presample (default `PRESAMPLE`, 0: none): at most that many EIF samples on the optimum of each
    non-adaptive level that runs before an adaptive one and is not continued by it (levels 1-3 of the seed
    ladder), no re-solve (`sampling.presample`), counted against the adaptive level's ``budget`` and recorded
    in its ``eif_history``.

    Returns a `LadderResult`; its ``solution.extra`` holds ``levels`` and ``eif_history`` (JSON-ready
    records), ``solved_physics`` / ``solved_level`` (what produced the answer) and ``nlp_iterations_ladder``,
    its ``solution.figure_data`` the objects plots.py draws.
    """
    with contextlib.nullcontext() if threads is None else blas_threads(threads):
        return _run_ladder(mission, levels=levels, num_segments=num_segments, surrogate=surrogate, source=source,
                           wind=wind, guess=guess, progress=progress, name=name, adaptive_options=adaptive_options,
                           max_cycles=max_cycles, reuse=reuse, intermediate_options=intermediate_options,
                           intermediate_segments=intermediate_segments, level_mu_init=level_mu_init,
                           loop_segments=loop_segments, checkpoint=checkpoint, simulate=simulate,
                           drop_levels=drop_levels, probe_max_iter=probe_max_iter, presample=presample,
                           before_simulation=before_simulation, on_surfaces=on_surfaces, keep_problem=keep_problem)


def _hopeless(mission):
    """True when the ideal delta-v of all the propellant is below the orbital speed (trajectory's pre-check)."""
    dv_ideal, dv_needed = T.ideal_delta_v(mission)
    return dv_ideal < dv_needed


def _run_ladder(mission, *, levels=None, num_segments=None, surrogate=None, source=None, wind=None,
                guess=None, progress=None, name=None, adaptive_options=None, max_cycles=None, reuse=True,
                intermediate_options=INTERMEDIATE_IPOPT, intermediate_segments=None, level_mu_init=None,
                loop_segments=None, checkpoint=None, simulate=True, drop_levels=False, probe_max_iter=PROBE_MAX_ITER,
                presample=PRESAMPLE, before_simulation=None, on_surfaces=None, keep_problem=False):
    """`run_ladder` without the BLAS thread limit."""
    say = progress or (lambda msg: None)
    t_start = _time.perf_counter()
    chosen = select_levels(mission, levels)
    if loop_segments is None:
        loop_segments = (adaptive_options or mission.adaptive).loop_segments
    plan = ladder_plan(mission, chosen, num_segments, reuse=reuse, intermediate_segments=intermediate_segments,
                       loop_segments=loop_segments)
    grids = [p.grid for p in plan]
    if source is None:
        source = aero_source(mission, run_root=aero_runs_dir(checkpoint) if checkpoint is not None else None)
    ckpt = LadderCheckpoint(checkpoint) if checkpoint is not None else None
    base = name or f"ladder_{T._phase_id(mission.name).lower()}"      # build_problem makes repeats unique
    top = probe_level(chosen, plan) if drop_levels and mission.optimizer.name.lower() == "ipopt" else 0
    probing = top > 0 and not _hopeless(level_mission(mission, chosen[0]))

    def factory_of(lv, surr=None):
        return (kriging_aero_factory(surrogate if surr is None else surr) if lv.aero == "kriging"
                else source_aero_factory(source) if lv.aero == "source" else None)

    def build(k, lv, start, wind_k, cap=None, surr=None):
        """Level k's own problem on its grid from ``start`` (a Solution, None: automatic) with the wind ``wind_k``
        (and the aero surrogate ``surr``, default the ladder's): (problem, set-up seconds)."""
        t0 = _time.perf_counter()
        prob = build_level_problem(level_mission(mission, lv), num_segments=grids[k],
                                   aero_factory=factory_of(lv, surr), wind=wind_k if lv.wind else None, guess=start,
                                   name=f"{base}_{k + 1}" + ("_probe" if cap else ""))
        return prob, _time.perf_counter() - t0

    # the wind surfaces are fitted in forked children while this process samples the aero surfaces, whose
    # tunings run in forked children too while this process sets up the probe's problem (`_fit_surfaces`)
    wind_job = start_wind_model(mission) if wind is None and any(lv.wind for lv in chosen) else None
    prebuilt = None             # the probe's (problem, set-up seconds), built while the surfaces were fitted
    try:
        if surrogate is None and any(lv.aero == "kriging" for lv in chosen):
            t0 = _time.perf_counter()
            placeholder = wind if wind_job is None else getattr(wind_job, "profile", None)
            prebuild = (lambda surr: build(top, chosen[top], guess, placeholder, cap=probe_max_iter, surr=surr)) \
                if probing and (placeholder is not None or not chosen[top].wind) else None
            try:
                surrogate, prebuilt = _fit_surfaces(mission, source, prebuild)
            except BaseException as err:        # the initial design's completed (paid) samples are kept
                if ckpt is not None:
                    with contextlib.suppress(Exception):
                        ckpt.write([], [], status=f"failed: {type(err).__name__}: {err}",
                                   samples=_failed_samples(source, err, with_log=True))
                raise
            say(f"aero surfaces: {surrogate.n_samples} LHS samples, {surrogate.settings['CD']['poly']}/"
                f"{surrogate.settings['CD']['corr']} (CD), {surrogate.settings['CL']['poly']}/"
                f"{surrogate.settings['CL']['corr']} (CL), {_time.perf_counter() - t0:.1f} s"
                + (", the probe's problem set up meanwhile" if prebuilt is not None else ""))
        if wind_job is not None:
            t0 = _time.perf_counter()
            wind, secs = wind_job.result()
            say(f"wind surfaces: {type(wind).__name__}, {secs:.1f} s"
                + (f" (beside the aero surfaces; {_time.perf_counter() - t0:.1f} s more)" if wind_job.forked else ""))
    finally:
        if wind_job is not None:
            wind_job.close()
    initial = copy.deepcopy(surrogate) if surrogate is not None else None
    (on_surfaces or (lambda *a: None))("fitted", surrogate, initial, wind, _truth_of(source))
    results = []
    prev, prev_name = guess, "given" if guess is not None else None
    held = None                 # (problem, level, segments) of the previous level, kept for reuse
    live = {"hist": []}              # EIF iterations of the running level, for the checkpoint

    def save(status="running", err=None):
        if ckpt is not None:
            ckpt.write(results, live["hist"], surrogate=surrogate,
                       n_initial=initial.n_samples if initial is not None else 0, status=status,
                       extra_samples=_failed_samples(source, err))

    def on_cycle(hist):
        live["hist"] = hist
        save()

    def solve_new(k, lv, start, start_name, cap=None, built=None):
        """Level k's own problem on its grid from ``start`` (a Solution, None: automatic), solved; ``cap``:
        at most that many iterations (the probe); ``built``: its (problem, set-up seconds) from `build`
        already. Returns (problem, Solution, iterations, stability applied, set-up seconds, guess text)."""
        lm = level_mission(mission, lv)
        prob, t_setup = built if built is not None else build(k, lv, start, wind, cap)
        settings = getattr(prob.driver, "opt_settings", None)
        if level_mu_init is not None and k > 0 and start is not None and settings is not None \
                and "mu_init" not in mission.optimizer.options:
            settings["mu_init"] = float(level_mu_init)
        intermediate_settings(settings, intermediate_options, plan[k])
        full_iter = settings.get("max_iter") if settings is not None else None
        cap = cap if settings is not None else None      # another driver: no cap (the probe is the solve)
        if cap is not None:
            settings["max_iter"] = int(min(cap, full_iter or cap))
        applied = stability_applied(prob)
        gtxt = "automatic" if start is None else f"warm: {start_name}"
        say(f"level {k + 1}/{len(chosen)} '{lv.name}': {grids[k]} segments, {gtxt} guess"
            + (f" (probe: at most {settings['max_iter']} iterations)" if cap is not None else "")
            + (" (stability W <= 1 requested, not in the trajectory yet: q*alpha only)"
               if lv.stability and lm.constraints.stability and not applied else ""))
        ok, it, msg, secs = T.run_problem(prob)
        if cap is not None and full_iter is not None:
            settings["max_iter"] = full_iter                # the EIF re-solves on this problem: the full count
        sol = T.extract_solution(prob, lm, converged=ok, nlp_iterations=it, wall_time=secs, message=msg)
        say(f"level {k + 1}: {'converged' if ok else 'NOT converged'} in {it} iterations, {secs:.1f} s, "
            f"final mass {sol.final_mass:.3f} kg ({msg})")
        return prob, sol, it, applied, t_setup, gtxt

    skipped, probed, probe_cost, presampled = [], None, None, 0
    answer = None               # (the last level's Solution, its problem) with keep_problem

    try:
        if probing:
            t0 = _time.perf_counter()
            prob, sol, it, applied, t_setup, gtxt = solve_new(top, chosen[top], prev, prev_name, cap=probe_max_iter,
                                                              built=prebuilt)
            if sol.converged:
                why = (f"level {top + 1} converged from the {'given' if prev is not None else 'automatic'} guess in "
                       f"{it} iterations (probe, at most {probe_max_iter}): the levels below it only provide its "
                       "starting point")
                skipped = [SkippedLevel(lv, why) for lv in chosen[:top]]
                probed = (top, prob, sol, it, applied, t_setup, gtxt + " (probe)", t0)
                say(f"levels 1-{top} skipped: {why}" if top > 1 else f"level 1 skipped: {why}")
            else:
                prob.cleanup()
                probe_cost = {"nlp_iterations": int(it), "wall_time_s": _time.perf_counter() - t0,
                              "outcome": f"not converged in {it} iterations ({sol.message}): every level runs"}
                say(f"probe of level {top + 1}: {probe_cost['outcome']}")
        start_at = probed[0] if probed is not None else 0
        for k, lv in enumerate(chosen):
            if k < start_at:
                continue
            lm = level_mission(mission, lv)
            nseg = grids[k]
            factory = factory_of(lv)
            t0 = _time.perf_counter()
            continue_on = held is not None
            if continue_on:
                prob = held[0]
                held = None
                prev_res = results[-1]
                sol = prev_res.solution
                it = 0
                applied = prev_res.stability_applied
                t_setup = 0.0
                if sol.converged:
                    gtxt = f"optimum of: {prev_res.level.name} (same NLP, not re-solved)"
                    say(f"level {k + 1}/{len(chosen)} '{lv.name}': same NLP as '{prev_res.level.name}', "
                        f"EIF loop from its optimum ({sol.final_mass:.3f} kg)")
                else:
                    # the same NLP from the same guess would fail the same way: go on from the last iterate
                    gtxt = f"last iterate of: {prev_res.level.name} (same NLP, not converged: re-solved from there)"
                    say(f"level {k + 1}/{len(chosen)} '{lv.name}': same NLP as '{prev_res.level.name}' (not "
                        f"converged): re-solving from its last iterate")
                    prob.driver.options["invalid_desvar_behavior"] = "ignore"
                    if hasattr(prob.driver, "opt_settings") and "mu_init" not in mission.optimizer.options:
                        prob.driver.opt_settings["mu_init"] = T.WARM_MU_INIT      # a guess of this very NLP
                    ok, it, msg, secs = T.run_problem(prob)
                    sol = T.extract_solution(prob, lm, converged=ok, nlp_iterations=it, wall_time=secs, message=msg)
                    say(f"level {k + 1}: {'converged' if ok else 'NOT converged'} in {it} iterations, {secs:.1f} s, "
                        f"final mass {sol.final_mass:.3f} kg ({msg})")
            elif k == 0 and _hopeless(lm):
                # not even an ideal burn of all the propellant reaches orbit: trajectory.solve reports it
                # without optimising, and no level above can do better
                sol = T.solve(lm, grids=[nseg or lm.grid.num_segments], simulate=False, name=f"{base}_{k + 1}",
                              aero_factory=factory, wind=wind if lv.wind else None)
                say(f"level {k + 1}: {sol.message}")
                res = LevelResult(lv, sol, 0, "automatic", bool(lv.stability and lm.constraints.stability), False,
                                  setup_time_s=0.0, num_segments=nseg)
                res.nlp_iterations_total = 0
                res.wall_time_s = _time.perf_counter() - t0
                results.append(res)
                break
            elif probed is not None and k == probed[0]:     # the probe's solve is this level's
                _, prob, sol, it, applied, t_setup, gtxt, t0 = probed
            else:
                prob, sol, it, applied, t_setup, gtxt = solve_new(k, lv, prev, prev_name)
            solved_by = prob                    # the problem this level's answer comes from (n2.html)
            res = LevelResult(lv, sol, surrogate.n_samples if surrogate is not None and lv.aero == "kriging" else 0,
                              gtxt,
                              bool(lv.stability and lm.constraints.stability), applied, setup_time_s=t_setup,
                              num_segments=plan[k].final_grid)
            if initial is not None:
                res.initial_eif = path_eif_along(sol, initial)
            if presample and not lv.adaptive and lv.aero == "kriging" and not plan[k].continued \
                    and any(x.adaptive for x in chosen[k + 1:]) and sol.converged:
                opts = adaptive_options or mission.adaptive
                n_pre = min(int(presample), int(opts.budget) - presampled)
                if n_pre > 0:
                    res.eif_history = [presample_on(sol, surrogate, source, n_pre, opts, label=f"level {k + 1}",
                                                    progress=say)]
                    presampled += len(res.eif_history[0].new_samples)
                    res.n_aero_samples = surrogate.n_samples
                    for h in res.eif_history:
                        h.num_segments = nseg
            total_it = it
            if probe_cost is not None and k == top:         # the failed probe was an attempt at this level
                res.probe = probe_cost
                total_it += probe_cost["nlp_iterations"]
                t0 -= probe_cost["wall_time_s"]
            if lv.adaptive:
                final_opts = intermediate_options if plan[k].final_intermediate else None
                final_name = f"{base}_{k + 1}_final"
                # a coarse loop's final problem is built beside the loop (`final`)
                built = final_solve.start(lm, lv, surrogate, wind, plan[k], final_opts, final_name) \
                    if plan[k].coarse_loop else None
                try:
                    sol, hist = adaptive_sampling(prob, lm, surrogate, source, solution=sol,
                                                  options=adaptive_options or mission.adaptive, progress=say,
                                                  max_cycles=max_cycles, on_cycle=on_cycle, already_added=presampled)
                    for h in hist:
                        h.num_segments = nseg
                    total_it += sum(h.nlp_iterations for h in hist[1:])
                    final_hook = (lambda: on_surfaces("final", surrogate, initial, wind, _truth_of(source))) \
                        if on_surfaces is not None and k == len(chosen) - 1 else None  # no later level refits them
                    if plan[k].coarse_loop:
                        res.loop_segments = nseg
                        # (the hook runs while the final solve does, in a child where one was forked)
                        sol, last, solved_by = final_solve.solve(lm, lv, surrogate, source, wind, sol, plan[k],
                                                                 final_opts, final_name, say, len(hist),
                                                                 built=built, keep=keep_problem, meanwhile=final_hook)
                        hist.append(last)
                        total_it += last.nlp_iterations
                    elif final_hook is not None:
                        final_hook()
                finally:                # the child is not left waiting after a failed loop
                    if built is not None:
                        built.close()
                res.eif_history = hist
                if continue_on and sol is hist[0].solution:     # no re-optimisation: never relabel level k-1's
                    sol = copy.copy(sol)
                    sol.extra = dict(sol.extra)
                res.solution = sol
                res.n_aero_samples = surrogate.n_samples
            if plan[k].continued and not lv.adaptive:
                held = (prob, lv, nseg)                  # the next level's EIF loop starts on this problem
            else:
                prob.cleanup()
            answer = (res.solution, solved_by) if keep_problem else None
            res.nlp_iterations_total = total_it
            res.wall_time_s = _time.perf_counter() - t0
            sol.nlp_iterations = total_it
            results.append(res)
            live["hist"] = []
            save()
            if not sol.converged and (sol.infeasibility or {}).get("verdict") == "insufficient performance":
                say(f"level {k + 1}: insufficient performance: the ladder stops here")
                break
            if sol.converged or prev is None or not getattr(prev, "converged", True):
                prev, prev_name = sol, lv.name
        if held is not None:
            held[0].cleanup()
    except BaseException as err:
        try:
            save(f"failed: {type(err).__name__}: {err}", err)
        except Exception:  # noqa: BLE001 - a checkpoint that cannot be written never hides the error
            pass
        raise
    save("done")
    out = LadderResult(results, surrogate, initial, source, wind, _time.perf_counter() - t_start,
                       mission=mission, truth=_truth_of(source), skipped=skipped)
    final = out.solution
    final.extra["levels"] = [r.record() for r in skipped] + [r.record() for r in results]
    final.extra["eif_history"] = [h.record() for r in results for h in r.eif_history]
    final.extra["ladder_wall_time_s"] = out.wall_time_s
    final.wall_time = out.wall_time_s          # summary.json wall_time_s: the whole ladder, not its last solve
    final.extra["aero_samples_evaluated"] = int(getattr(getattr(source, "inner", source), "n_evaluations", 0))
    if hasattr(source, "n_cached"):             # a resumed run (aero_data.CachedAeroSource)
        final.extra["aero_samples_from_cache"] = int(source.n_cached)
    final.figure_data = out        # plots.py draws the ladder figures from it
    if answer is not None and answer[0] is final:
        final.extra["problem"] = answer[1]      # for n2.html; results.py does not write it
    _honest_summary(mission, out, wind, say, simulate, before_simulation)
    return out


def _fit_surfaces(mission, source, prebuild=None):
    """The initial aero surfaces of the mission (`sources.initial_surrogate`: its samples evaluated here) and
    ``prebuild(surrogate)``'s value (or None). With ``[surrogates.aero] tune`` and a ``prebuild``, both
    coefficients' SCVR tunings run in forked children (`AeroSurrogate.start_tuning`) while this process makes that
    call (the probe's problem set up, holding the surrogate object the tunings then fill in place: nothing reads it
    before its first compute); otherwise the fit as `initial_surrogate` makes it and no call. The same surfaces
    either way."""
    if prebuild is None or not mission.surrogates.aero.tune:
        return initial_surrogate(mission, source), None
    surrogate = initial_surrogate(mission, source, fit=False)
    tuning = surrogate.start_tuning()
    try:
        built = prebuild(surrogate)
    except BaseException:
        for job in tuning.values():
            job.close()
        raise
    surrogate.refit(retune=True, started=tuning)
    return surrogate, built


def _honest_summary(mission, out, wind, say, simulate, before_simulation=None):
    """The ladder's answer reported like a single solve's: simulated with the physics and surfaces of the
    level that produced it, that physics (``extra['solved_physics']``) and the ladder's NLP iterations
    (``extra['nlp_iterations_ladder']``; ``nlp_iterations`` stays the last level's)."""
    final, last = out.solution, out.levels[-1]
    lm = level_mission(mission, last.level)
    final.extra["solved_physics"] = dataclasses.asdict(lm.physics)
    final.extra["solved_level"] = last.level.name
    final.extra["nlp_iterations_ladder"] = int(sum(r.nlp_iterations_total for r in out.levels))
    if simulate and final.converged:
        if before_simulation is not None:
            before_simulation(final)
        factory = kriging_aero_factory(out.surrogate) if last.level.aero == "kriging" else None
        T.attach_simulation_and_dropped_stages(lm, final, aero_factory=factory, wind=wind if last.level.wind else None,
                                               say=say)
