"""The EIF outer loop on one problem (seed Sec. IV): optimise -> EIF -> sample -> refit -> re-optimise on
the SAME `om.Problem` (`adaptive_sampling`), every iteration kept (`EIFIteration`)."""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from .. import constants as C
from .. import trajectory as T
from ..mission import AdaptiveOptions
from .eif_path import EIFPath, _truth_of, admissible, path_eif_along, select_samples, surrogate_quality
from .sensitivity import aero_sensitivities, has_multipliers, sensitivity_scores

def _trajectory_module(mission):
    """The module that runs and extracts a mission's problem: `reentry` for ``type = "reentry"``, else
    `trajectory`."""
    if getattr(mission, "type", None) == "reentry":
        from .. import reentry
        return reentry
    return T


def _optimum_text(solution):
    """The optimum's figure of merit for the progress messages (final mass, or a reentry's crossrange)."""
    if "crossrange_deg" in solution.extra:
        return f"crossrange {solution.extra['crossrange_deg']:.5f} deg"
    return f"final mass {solution.final_mass:.3f} kg"


# ======================================================================================================
# The adaptive loop on one problem
# ======================================================================================================

@dataclass
class EIFIteration:
    """One outer iteration: the optimum it started from, the EIF there, the samples it added."""
    iteration: int
    n_samples: int                      # samples in the surrogate when the EIF was evaluated
    final_mass_kg: float                # optimum the EIF was evaluated on
    converged: bool
    nlp_iterations: int
    wall_time_s: float
    eif_max: dict                       # CD, CL, combined
    new_samples: list                   # [{mach, alpha_deg, CD, CL, time_s, eif_CD, eif_CL}]
    rejected: int
    quality: dict
    stop: str = ""                      # why the loop stopped after this iteration ("" if it did not)
    num_segments: int = 0               # segments per phase of the optimum (0: not recorded)
    criterion: str = "eif"              # the criterion that chose the samples (`criterion_of`)
    path: EIFPath = field(default=None, repr=False)
    solution: object = field(default=None, repr=False)

    def record(self):
        """JSON-ready dict (no arrays)."""
        return {"iteration": self.iteration, "n_samples": self.n_samples, "final_mass_kg": self.final_mass_kg,
                "converged": self.converged, "nlp_iterations": self.nlp_iterations,
                "wall_time_s": self.wall_time_s, "eif_max": self.eif_max, "new_samples": self.new_samples,
                "rejected_candidates": self.rejected, "quality": self.quality, "stop": self.stop,
                "num_segments": self.num_segments, "criterion": self.criterion}


def path_reynolds(solution, path, idx):
    """Re' (1/m, `user_sources.unit_reynolds`) of the flight at the dense path's points ``idx``: from the
    nodes' density, pressure and airspeed, interpolated linearly in time within the point's phase (as
    the dense path's M and alpha); None when the timeseries has no rho, p or airspeed."""
    from ..surrogates.user_sources import unit_reynolds
    ts = solution.timeseries
    if not all(k in ts for k in ("rho", "p", "airspeed")):
        return None
    t_all, ph_all = np.asarray(ts["time"], float).ravel(), np.asarray(ts["phase"]).astype(str)
    re_nodes = unit_reynolds(*(np.asarray(ts[k], float).ravel() for k in ("rho", "p", "airspeed")))
    out = np.empty(len(idx))
    for j, i in enumerate(idx):
        sel = ph_all == str(path.dense_phase[i])
        t, keep = np.unique(t_all[sel], return_index=True)
        out[j] = np.interp(path.dense_time[i], t, re_nodes[sel][keep])
    return out


#: Whether EIF re-solves start IPOPT from the previous optimum's multipliers (IpoptDriver
#: warm_start_multipliers). On since 23 Dec 2026: with the coarse loop (batch 1, 6 segments, the loose exit) a
#: re-solve after one new sample took 3-10 iterations instead of 6-15; `bench/adaptive.py --ensemble 0,1,2,3
#: --configs full,cold-loop` with and without `--warm-multipliers`: NLP iterations (median) 278 against 370 for
#: the full ladder, 234 against 334 for the cold run with the same loop, CPU 0.92x and 0.85x, the same final-mass
#: errors to 0.1 kg (docs/method.md). Off before (an older loop: 10 segments, batch 5, where the first re-solve
#: after level 4 took up to 174 iterations with them).
WARM_MULTIPLIERS = True


def adaptive_sampling(prob, mission, surrogate, source, *, solution=None, options=None, progress=None,
                      max_cycles=None, on_cycle=None, already_added=0):
    """The EIF outer loop on an already set-up (and, if ``solution`` is given, already solved) problem.

    Each cycle: EIF along the current optimum -> ``select_samples`` -> evaluate ``source`` there ->
    add to ``surrogate`` and refit IN PLACE -> re-run the driver of the SAME problem from the current
    point -> extract the new optimum. Stops when ``options.budget`` samples have been added, the largest
    combined EIF is below ``options.eif_tol``, no admissible candidate is left, or after ``max_cycles``.

    Returns (final Solution, [EIFIteration]); the last iteration evaluates the EIF of the final optimum
    and adds no sample (its ``stop`` says why the loop ended). ``on_cycle(history)``, if given, is called
    with the list of EIFIteration so far as soon as each batch of samples is in the surrogate (before the
    re-optimisation) and at the stop: the ladder's checkpoint. ``already_added``: samples taken before the
    loop that count against ``options.budget`` (`presample` on the ladder's cheaper levels).

    A reentry mission (``type = "reentry"``, a `reentry.build_problem` problem with a Kriging
    ``aero_factory``) is run and extracted by `reentry` instead of `trajectory`; without ``options`` it
    uses the defaults of `mission.AdaptiveOptions` (a reentry file has no ``[adaptive]``). Its
    ``final_mass_kg`` is the constant vehicle mass: the figure of merit is ``solution.extra["crossrange_deg"]``.
    """
    say = progress or (lambda msg: None)
    notify = on_cycle or (lambda history: None)
    opt = options or getattr(mission, "adaptive", None) or AdaptiveOptions()
    truth = _truth_of(source)
    traj = _trajectory_module(mission)
    # IPOPT leaves a duration at its upper bound plus a rounding hair: let the restart push it back inside
    prob.driver.options["invalid_desvar_behavior"] = "ignore"
    settings = getattr(prob.driver, "opt_settings", None)
    if traj is T and settings is not None and "mu_init" not in mission.optimizer.options:
        # every re-solve restarts from the current optimum: a warm start (trajectory.set_initial_guess's
        # rule), whatever the first solve used (a cold one or a ladder level: IPOPT's 0.1)
        settings["mu_init"] = T.WARM_MU_INIT
    if WARM_MULTIPLIERS and "warm_start_multipliers" in prob.driver.options:
        # and from the previous optimum's multipliers: only the surrogate changed
        prob.driver.options["warm_start_multipliers"] = True
    if solution is None:
        ok, it, msg, secs = traj.run_problem(prob)
        solution = traj.extract_solution(prob, mission, converged=ok, nlp_iterations=it, wall_time=secs,
                                         message=msg)
    history = []
    added = int(already_added)
    cycle = 0
    criterion = criterion_of(opt, prob, traj, say)
    while True:
        path = path_eif_along(solution, surrogate)
        emax = path.max_eif()
        fq = float(getattr(opt, "min_q_fraction", 0.0))
        if criterion == "sensitivity":
            path.dense_score = sensitivity_scores(path, aero_sensitivities(prob, mission, solution), surrogate)
            emax["sensitivity"] = float(np.max(path.dense_score))
        crit = path.dense_eif["combined"] if path.dense_score is None else path.dense_score
        if fq > 0.0 or path.dense_score is not None:    # the stop test sees only where a sample may go
            emax["combined_admissible"] = float(np.max(crit[admissible(path, fq)]))
        quality = surrogate_quality(surrogate, path, truth)
        rec = EIFIteration(cycle, surrogate.n_samples, float(solution.final_mass), bool(solution.converged),
                           int(solution.nlp_iterations), float(solution.wall_time), emax, [], 0, quality,
                           path=path, solution=solution, criterion=criterion)
        history.append(rec)
        remaining = int(opt.budget) - added
        if remaining <= 0:
            rec.stop = "budget spent"
        elif emax.get("combined_admissible", emax["combined"]) < float(opt.eif_tol):
            rec.stop = (f"max EIF {emax.get('combined_admissible', emax['combined']):.3g} below eif_tol "
                        f"{float(opt.eif_tol):.3g}" + (f" where q >= {fq:g} max q" if fq > 0.0 else ""))
        elif max_cycles is not None and cycle >= max_cycles:
            rec.stop = "max_cycles reached"
        if rec.stop:
            say(f"adaptive: stop ({rec.stop}) with {surrogate.n_samples} samples")
            notify(history)
            break
        pts, rej = _take_samples(solution, path, surrogate, source, min(int(opt.batch), remaining), opt, rec)
        if pts.shape[0] == 0:
            rec.stop = "no admissible candidate (all maxima too close to samples)"
            say(f"adaptive: stop ({rec.stop})")
            notify(history)
            break
        added += pts.shape[0]
        notify(history)                 # the new (expensive) samples are on disk before the re-solve
        say(f"adaptive {cycle + 1}: +{pts.shape[0]} sample(s) at " + ", ".join(
            f"(M {p[0]:.3f}, alpha {p[1] / C.DEG:.2f} deg)" for p in pts)
            + f", max EIF CD {emax['CD']:.3g}, CL {emax['CL']:.3g}; re-optimising")
        ok, it, msg, secs = traj.run_problem(prob)         # same problem, from the current optimum
        solution = traj.extract_solution(prob, mission, converged=ok, nlp_iterations=it, wall_time=secs,
                                         message=msg)
        say(f"adaptive {cycle + 1}: {'converged' if ok else 'NOT converged'} in {it} iterations, "
            f"{secs:.1f} s, {_optimum_text(solution)}")
        cycle += 1
    return solution, history


def criterion_of(opt, prob, traj, say):
    """The criterion the loop uses: ``opt.criterion``, except that "sensitivity" (the default) needs an
    ascent problem solved by IPOPT (its multipliers): on another optimizer, or a reentry, the loop uses
    "eif" and says so (``say`` and each iteration's ``criterion``)."""
    crit = getattr(opt, "criterion", "eif")
    if crit == "sensitivity" and (traj is not T or not has_multipliers(prob.driver)):
        why = "a reentry" if traj is not T else "an optimizer other than IPOPT (no multipliers)"
        say(f"adaptive: criterion \"sensitivity\" needs an ascent solved by IPOPT; {why}: using \"eif\"")
        return "eif"
    return crit


def _take_samples(solution, path, surrogate, source, n, opt, rec):
    """Select up to ``n`` points on ``path`` (`select_samples`; the path of ``solution``), evaluate ``source``
    there (with the flight's Re' when the source uses it, `path_reynolds`) and refit ``surrogate`` in
    place; the samples go to ``rec.new_samples``. Returns (points, maxima rejected)."""
    fq = float(getattr(opt, "min_q_fraction", 0.0))
    pts, idx, rej = select_samples(path, surrogate, n, float(opt.min_distance), min_q_fraction=fq)
    rec.rejected = rej
    if pts.shape[0] == 0:
        return pts, rej
    re = path_reynolds(solution, path, idx) if getattr(source, "uses_re", False) else None
    cd, cl = source.evaluate(pts[:, 0], pts[:, 1], re=re)        # AeroSurrogate.sample with the Re'
    surrogate.add_samples(pts[:, 0], pts[:, 1], cd, cl, retune=bool(opt.retune))
    for j, i in enumerate(idx):
        rec.new_samples.append({"mach": float(pts[j, 0]), "alpha_deg": float(pts[j, 1] / C.DEG),
                                "CD": float(cd[j]), "CL": float(cl[j]), "time_s": float(path.dense_time[i]),
                                "phase": str(path.dense_phase[i]),
                                **({} if re is None else {"re_per_m": float(re[j])}),
                                "q_fraction": float(path.dense_q[i] / max(np.max(path.dense_q), 1e-300)),
                                "eif_CD": float(path.dense_eif["CD"][i]),
                                "eif_CL": float(path.dense_eif["CL"][i]),
                                **({} if path.dense_score is None else
                                   {"sensitivity_score": float(path.dense_score[i])})})
    return pts, rej


def presample(solution, surrogate, source, n, options, *, label="", progress=None):
    """EIF samples on a cheaper level's optimum (`run_ladder` ``presample``): up to ``n`` points at the
    largest maxima of the combined EIF along ``solution``'s path (`select_samples`, the ``options``'
    ``min_distance`` and ``min_q_fraction``), evaluated and added to ``surrogate`` (refit in place), with
    no re-solve: the next level's solve is the one that sees them. Returns the `EIFIteration` (``stop``
    says where the samples were taken)."""
    path = path_eif_along(solution, surrogate)
    rec = EIFIteration(0, surrogate.n_samples, float(solution.final_mass), bool(solution.converged),
                       int(solution.nlp_iterations), float(solution.wall_time), path.max_eif(), [], 0,
                       surrogate_quality(surrogate, path, _truth_of(source)), path=path, solution=solution)
    pts, _ = _take_samples(solution, path, surrogate, source, int(n), options, rec)
    rec.stop = f"presample on {label or 'a cheaper level'}: {pts.shape[0]} sample(s), no re-solve"
    if progress is not None:
        progress(f"presample: +{pts.shape[0]} sample(s) on the optimum of {label or 'this level'} at "
                 + ", ".join(f"(M {p[0]:.3f}, alpha {p[1] / C.DEG:.2f} deg)" for p in pts))
    return rec
