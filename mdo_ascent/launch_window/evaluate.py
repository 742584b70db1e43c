"""One sounding: the trajectory re-optimised through its wind (`solve_with_wind`), from the planning optimum and
then the recovery starts, checked by the explicit simulation, as one table row (`evaluate_sounding`)."""
from __future__ import annotations

import os
import time as _time
import traceback
import uuid
from pathlib import Path

import numpy as np

from .soundings import launch_mission, sounding_wind, wind_fit
from .tables import GUESS_KEYS
from .verdict import GO, NO_GO, NO_VERDICT, failed_row, solution_row


#: IPOPT's initial barrier parameter for a sounding warm started from the planning optimum. A new wind moves
#: the optimum and changes the active set (q*alpha, W): a barrier too small to let the iterates leave the old
#: active set costs iterations. Measured (seed two-stage, 4 segments, spline wind; cold start 459 iterations
#: on s10): mu_init 1e-6 (trajectory.WARM_MU_INIT, right for a mesh refinement) 291 iterations, 1e-4 185,
#: 1e-3 264 (s11), 1e-2 58 (s10) / 93 (s11) / 30 (s01), 1e-1 409 (s11) / 53 (s01). These counts move by
#: 2-10x with the planning optimum they start from (L-BFGS excursions, docs/method.md): with the w_max = 0.1
#: planning optimum s01 took 370 (1e-2), 500+ (1e-6), 179 (1e-1); SOUNDING_IPOPT's exit brought it to 16.
SOUNDING_WARM_MU_INIT = 1e-2

#: IPOPT exit of a sounding's re-optimisation (warm or cold; not of the planning optimum): objective change
#: 1e-5 relative (0.1 kg on 1e4 kg) over 5 iterations, constraints as the trajectory's (1e-5 driver-scaled).
#: A GO/NO-GO needs the constraints, not the last 0.01 kg, and the L-BFGS tail after the optimum is found is
#: long (docs/method.md). Measured (4 segments, warm, mu_init 1e-2): s01 370 -> 16 iterations, s10 273 -> 156,
#: final masses within 0.2 kg. Keys set in the mission's [optimizer] options take precedence.
SOUNDING_IPOPT = {"acceptable_obj_change_tol": 1e-5, "acceptable_iter": 5}


#: recovery of a sounding whose first start did not converge (`evaluate_sounding`, `run_launch_window`): the
#: starts tried in this order (`start_order`), each bounded by RECOVERY_MAX_ITER IPOPT iterations (--max-iter
#: bounds the first start only):
#: the nearest converged sounding's optimum, a coarser grid (RECOVERY_COARSE_SEGMENTS per phase, at most half the
#: mission's and at least 2, warm from the
#: planning optimum) then the mission grid warm from it, the automatic (cold) guess.
RECOVERY_MAX_ITER = 300
RECOVERY_COARSE_SEGMENTS = 4
RECOVERY_STARTS = ("nearest converged sounding", "coarser grid then mission grid", "cold automatic guess")


def mission_segments(mission):
    """The largest number of segments of any phase of `mission`'s grid."""
    return max([mission.grid.num_segments, *mission.grid.segments.values()])


def start_order(mission, guess, *, cold=False, first=True, recover=True, nearest=None):
    """The starts of one sounding, in the order they are tried: a list of ``(label, guess, coarse)`` (coarse: the
    segments of a coarse grid solved first, 0: none). The one order of every path (serial, process pool, MPI).

    first: the first start (the planning optimum, or the cold automatic guess when `cold`) is tried; False for a
    recovery pass, whose first start was tried before. recover: then the recovery starts (RECOVERY_STARTS):
    `nearest` (``(name, timeseries)`` of the nearest converged sounding's optimum) when given, the coarse grid
    (RECOVERY_COARSE_SEGMENTS, at most half the mission's, at least 2) then the mission grid, the cold guess
    (unless the first start was cold already)."""
    starts = []
    if first:
        starts.append(("cold automatic guess", None, 0) if cold else ("planning optimum", guess, 0))
    if recover:
        if nearest is not None:
            starts.append((f"nearest converged sounding {nearest[0]}", nearest[1], 0))
        n_coarse = min(RECOVERY_COARSE_SEGMENTS, mission_segments(mission) // 2)
        if n_coarse >= 2:               # measured: a 1-segment grid ran to 500 iterations unconverged
            starts.append((RECOVERY_STARTS[1], None if cold else guess, n_coarse))
        if not cold:
            starts.append((RECOVERY_STARTS[2], None, 0))
    return starts


def build_with_wind(mission, wind, *, guess=None, aero_factory=None, name=None, comm=None, max_iter=None,
                    ipopt=None):
    """A set-up problem of `trajectory.build_problem` flying through `wind`, holding `guess` (a Solution or
    timeseries: warm start) or the automatic guess. comm: the communicator of the problem (MPI.COMM_SELF
    for a problem run on one rank only; None: OpenMDAO's default). max_iter: IPOPT iteration limit (None:
    the mission's). ipopt: IPOPT settings (keys of the mission's [optimizer] options win)."""
    import inspect
    from .. import trajectory as T
    kw = dict(num_segments=None, setup=False, name=name or f"lw_{os.getpid()}_{uuid.uuid4().hex[:8]}",
              aero_factory=aero_factory)
    if "comm" in inspect.signature(T.build_problem).parameters:
        kw["comm"] = comm                   # the constructor of a COMM_WORLD problem is collective under MPI
    if "wind" in inspect.signature(T.build_problem).parameters:
        prob = T.build_problem(mission, wind=wind, **kw)
    else:                                   # older trajectory: put the wind into the ODE options
        from ..adaptive import _phases_before_setup
        prob = T.build_problem(mission, **kw)
        for ph in _phases_before_setup(prob):
            ph.options["ode_init_kwargs"]["wind_profile"] = wind
    if comm is not None:
        prob.comm = comm                    # before setup: the model and driver take the problem's comm
    prob.setup(check=False)
    T.set_initial_guess(prob, mission, guess)
    opt = getattr(prob.driver, "opt_settings", None)
    if guess is not None and opt is not None and "mu_init" not in mission.optimizer.options \
            and mission.optimizer.name.lower() == "ipopt":
        opt["mu_init"] = SOUNDING_WARM_MU_INIT
    if opt is not None and mission.optimizer.name.lower() == "ipopt":
        opt.update({k: v for k, v in (ipopt or {}).items() if k not in mission.optimizer.options})
    if max_iter is not None and opt is not None:
        opt["max_iter"] = int(max_iter)
    return prob


def solve_with_wind(mission, wind, *, guess=None, aero_factory=None, name=None, comm=None, max_iter=None,
                    ipopt=None):
    """Optimise `mission` (wind on, its grid) through `wind` from `guess` (warm) or the automatic guess.
    Returns a Solution (never raises on a failed optimisation)."""
    from .. import trajectory as T
    t0 = _time.perf_counter()
    prob = build_with_wind(mission, wind, guess=guess, aero_factory=aero_factory, name=name, comm=comm,
                           max_iter=max_iter, ipopt=ipopt)
    ok, iters, msg, secs = T.run_problem(prob)
    sol = T.extract_solution(prob, mission, converged=ok, nlp_iterations=iters, wall_time=secs, message=msg)
    sol.wall_time = _time.perf_counter() - t0
    prob.cleanup()
    return sol


def _solve_start(mission, wind, start, guess, coarse, *, aero_factory, name, comm, max_iter):
    """One start of a sounding: a Solution (coarse: the number of segments of a coarse grid solved first, the
    mission grid then warm from it; the iterations are the sum)."""
    if not coarse:
        return solve_with_wind(mission, wind, guess=guess, aero_factory=aero_factory, name=name, comm=comm,
                               max_iter=max_iter, ipopt=SOUNDING_IPOPT)
    mc = launch_mission(mission, coarse)
    sc = solve_with_wind(mc, wind, guess=guess, aero_factory=aero_factory, name=name + "_coarse", comm=comm,
                         max_iter=max_iter, ipopt=SOUNDING_IPOPT)
    if not sc.converged:
        sc.message = f"coarse grid ({coarse} segments) did not converge: {sc.message}"
        return sc
    sol = solve_with_wind(mission, wind, guess=sc.timeseries, aero_factory=aero_factory, name=name, comm=comm,
                          max_iter=max_iter, ipopt=SOUNDING_IPOPT)
    sol.nlp_iterations += sc.nlp_iterations
    sol.wall_time += sc.wall_time
    return sol


#: relative tolerance of the explicit simulation check (`trajectory.simulate_solution`'s RK45; DOP853 at 1e-6 until
#: 24 Dec 2026, measured then on s01's optimum: 98.32 m at 1e-6 against 98.77 m at 1e-9). On the seed main job's
#: answer (`bench/simulate.py seed`): RK45 at 1e-7 811 right-hand sides, its terminal position error 0.12 m from
#: DOP853 at 1e-12's (110.05 m), against DOP853 at 1e-6's 1105 and 0.14 m: the integration adds a fraction of a
#: metre to an error of the collocation judged against 656 m.
SIM_CHECK_RTOL = 1e-7              # = trajectory.SIMULATION_RTOL since 24 Dec 2026


def simulation_check(mission, sol, wind, *, aero_factory=None, comm=None):
    """The optimal controls of `sol` integrated explicitly through `wind` (`trajectory.simulate_solution`):
    a dict with the terminal errors, ``adequate`` (below `trajectory.SIMULATION_REL_TOL` of the target radius
    and speed) and a one-word ``sim_check`` for the table ('ok', 'NOT ok', 'failed')."""
    from ..trajectory import simulate_solution
    try:
        sim = simulate_solution(mission, sol, aero_factory=aero_factory, wind=wind, rtol=SIM_CHECK_RTOL, comm=comm)
    except Exception as err:  # noqa: BLE001 - reported, never raised
        return {"sim_check": "failed", "error": f"{type(err).__name__}: {' '.join(str(err).split())}"}
    out = {k: sim[k] for k in ("position_m", "velocity_m_s", "mass_kg", "adequate", "threshold_position_m",
                               "threshold_velocity_m_s")}
    out["sim_check"] = "ok" if sim["adequate"] else "NOT ok"
    return out


#: the grid check of a GO whose explicit simulation misses the final state (`grid_check`): the sounding re-solved on
#: GRID_CHECK_FACTOR times the mission's segments per phase, warm from the mission grid's optimum, bounded by
#: RECOVERY_MAX_ITER iterations
GRID_CHECK_FACTOR = 2


def _sim_note(sim):
    if sim["sim_check"] == "failed":
        return "explicit simulation through the sounding failed: " + sim.get("error", "")
    return (f"explicit simulation through the sounding misses the final state by {sim['position_m']:.0f} m, "
            f"{sim['velocity_m_s']:.2f} m/s (grid tolerance {sim['threshold_position_m']:.0f} m, "
            f"{sim['threshold_velocity_m_s']:.2f} m/s)")


def grid_check(mission, sol, wind, *, name="x", aero_factory=None, comm=None, max_iter=RECOVERY_MAX_ITER,
               planning_mass=None, min_margin=0.0):
    """Re-check a GO whose explicit simulation misses the final state (the grid is too coarse for the sounding):
    the sounding re-solved on GRID_CHECK_FACTOR times the mission's segments (every phase), warm from `sol`,
    bounded by `max_iter` iterations, its limits judged and its optimum simulated. A dict (the row's
    ``grid_check``): ``segments``, ``converged``, ``verdict`` (of the finer grid), ``reason``, ``iterations``,
    ``wall_time_s``, ``final_mass_kg``, ``max_W``, ``max_q_alpha_kPa_deg``, ``sim_check`` and ``simulation``."""
    n = GRID_CHECK_FACTOR * mission_segments(mission)
    mf = launch_mission(mission, n)
    fine = solve_with_wind(mf, wind, guess=sol.timeseries, aero_factory=aero_factory, comm=comm,
                           name=f"lw_{name}_grid{n}_{os.getpid()}_{uuid.uuid4().hex[:6]}", max_iter=max_iter,
                           ipopt=SOUNDING_IPOPT)
    out = {"segments": n, "converged": bool(fine.converged), "iterations": int(fine.nlp_iterations),
           "wall_time_s": float(fine.wall_time), "max_iter": int(max_iter)}
    if not fine.converged:
        return {**out, "verdict": None, "reason": " ".join(str(fine.message).split()), "sim_check": None}
    frow = solution_row(mf, fine, name, wind=wind, aero_factory=aero_factory, planning_mass=planning_mass,
                        min_margin=min_margin, comm=comm)
    sim = simulation_check(mf, fine, wind, aero_factory=aero_factory, comm=comm)
    out.update({k: frow.get(k) for k in ("verdict", "reason", "final_mass_kg", "payload_margin_kg", "max_W",
                                         "W_source", "max_q_alpha_kPa_deg")})
    out.update(sim_check=sim["sim_check"], simulation=sim)
    return out


def apply_grid_check(row, gc, n_mission):
    """The verdict of a mission-grid GO after its `grid_check` `gc`: GO confirmed (the finer grid GO too), NO-GO
    (the finer grid violates a limit: its reasons), NO VERDICT (the finer grid did not converge: a GO that cannot
    be confirmed is not given). Sets ``grid_check`` (the dict), ``grid_verdict`` (the CSV's one-liner), the
    verdict and the reason; returns the row."""
    n = gc["segments"]
    row["grid_check"] = gc
    row["iterations"] = int(row.get("iterations", 0)) + gc["iterations"]
    sim = row.get("simulation") or {}
    miss = _sim_note(sim) if sim else "explicit simulation misses the final state"
    base = f"{miss} on {n_mission} segments"
    if not gc["converged"]:
        row["verdict"] = NO_VERDICT
        row["grid_verdict"] = f"not converged on {n}"
        note = (f"GO on {n_mission} segments not confirmed: {base}, and the {n}-segment re-check did not converge "
                f"in {gc['max_iter']} iterations ({gc['reason']})")
    elif gc["verdict"] == GO:
        row["grid_verdict"] = f"GO confirmed on {n}"
        w = "" if gc.get("max_W") is None else f", max W {gc['max_W']:.4g}"
        note = (f"{base}; GO confirmed on {n} segments ({gc['final_mass_kg']:.1f} kg{w}, explicit simulation "
                f"{gc['sim_check']})")
    else:
        row["verdict"] = NO_GO
        row["grid_verdict"] = f"NO-GO on {n}"
        note = f"{base}; on {n} segments: {gc['reason']}"
    row["reason"] = "; ".join(x for x in (row.get("reason"), note) if x)
    return row


def evaluate_sounding(mission, sounding_path, guess, *, wind_model=None, tune=None, cold=False,
                      planning_mass=None, min_margin=0.0, aero_factory=None, comm=None, max_iter=None,
                      recover=True, nearest=None, previous=None, simulate=True, recovery_max_iter=RECOVERY_MAX_ITER,
                      check_grid=True):
    """Re-optimise `mission` through one sounding and return its table row; never raises.

    guess: the planning optimum (warm start); ``cold=True`` starts from the automatic guess instead.
    max_iter: the IPOPT iteration limit of the first start (None: the mission's optimizer.max_iter).
    recover: when the first start does not converge, try the recovery starts in turn (RECOVERY_STARTS, each
    bounded by `recovery_max_iter` IPOPT iterations) until one converges: `nearest` (``(name, timeseries)``
    of the nearest converged sounding's optimum, when given), the coarse grid then the mission grid, the cold
    automatic guess. previous: the row of an earlier pass whose first start failed (its attempts are kept,
    the first start is not repeated). The row's ``start`` names the start that converged, ``attempts`` every
    start tried. simulate: a converged optimum is checked by the explicit simulation (`simulation_check`).
    check_grid: a GO whose explicit simulation misses the final state ('NOT ok') is re-checked on a finer grid
    (`grid_check`, bounded like a recovery start) and confirmed, turned NO-GO or NO VERDICT (`apply_grid_check`).
    """
    path = Path(sounding_path)
    name = path.stem
    t0 = _time.perf_counter()
    attempts = list((previous or {}).get("attempts") or [])
    try:
        wind = sounding_wind(mission, path, model=wind_model, tune=tune)
        timing = {"wind_surfaces_s": _time.perf_counter() - t0}
        try:
            fit = wind_fit(wind, path, mission.wind.direction_convention)
        except Exception as err:  # noqa: BLE001 - reported, never raised
            fit = {"error": f"{type(err).__name__}: {err}"}
        starts = start_order(mission, guess, cold=cold, first=previous is None, recover=recover, nearest=nearest)
        bound = int(recovery_max_iter)
        sol = best = None
        n_prev = len(attempts)
        for k, (label, g, coarse) in enumerate(starts):
            first = previous is None and k == 0
            sol = _solve_start(mission, wind, label, g, coarse, aero_factory=aero_factory,
                               name=f"lw_{name}_{os.getpid()}_{uuid.uuid4().hex[:6]}", comm=comm,
                               max_iter=max_iter if first else bound)
            attempts.append({"start": label, "converged": bool(sol.converged), "iterations": int(sol.nlp_iterations),
                             "wall_time_s": float(sol.wall_time), "max_iter": max_iter if first else bound,
                             "outcome": "converged" if sol.converged else " ".join(str(sol.message).split())})
            if best is None or sol.converged:
                best = sol                  # the reported trajectory: the converged one, else the first start's
            if sol.converged:
                break
        timing["solves_s"] = float(sum(a["wall_time_s"] for a in attempts[n_prev:]))
        t1 = _time.perf_counter()
        row = solution_row(mission, best, name, wind=wind, aero_factory=aero_factory, planning_mass=planning_mass,
                           min_margin=min_margin, comm=comm, attempts=attempts)
        timing["stability_check_s"] = _time.perf_counter() - t1
        row["timing"] = timing
        row["start"] = attempts[-1]["start"] if best.converged else "none converged"
        row["wind_fit"] = fit
        row["wind_fit_max_error_m_s"] = fit.get("max_vector_error_m_s")
        row["wind_fit_shear_ratio"] = fit.get("shear_ratio")
        row["wind_misfit"] = fit.get("misfit")
        if fit.get("misfit"):
            row["reason"] = "; ".join(x for x in (row.get("reason"), "wind surface misfits the sounding: "
                                                  + fit["misfit_reason"]) if x)
        row["iterations"] = int(sum(a["iterations"] for a in attempts))
        if best.converged:
            row["_guess"] = {k: np.asarray(best.timeseries[k]) for k in GUESS_KEYS}
            if simulate:
                t1 = _time.perf_counter()
                sim = row["simulation"] = simulation_check(mission, best, wind, aero_factory=aero_factory, comm=comm)
                row["sim_check"] = sim["sim_check"]
                timing["simulation_s"] = _time.perf_counter() - t1
                if sim["sim_check"] == "NOT ok" and check_grid and row["verdict"] == GO:
                    t1 = _time.perf_counter()
                    gc = grid_check(mission, best, wind, name=name, aero_factory=aero_factory, comm=comm,
                                    max_iter=bound, planning_mass=planning_mass,
                                    min_margin=min_margin)
                    apply_grid_check(row, gc, mission_segments(mission))
                    timing["grid_check_s"] = _time.perf_counter() - t1
                elif sim["sim_check"] != "ok":
                    note = _sim_note(sim) + (": the verdict is the grid's, a finer --segments checks it"
                                             if sim["sim_check"] == "NOT ok" else "")
                    row["reason"] = "; ".join(x for x in (row.get("reason"), note) if x)
    except Exception as err:  # noqa: BLE001 - one bad sounding must not stop the others
        tb = traceback.format_exc(limit=3)
        row = failed_row(name, f"evaluation raised {type(err).__name__}: {' '.join(str(err).split())}",
                         _time.perf_counter() - t0)
        row["traceback"] = tb
        row["attempts"] = attempts
        row["start"] = "none converged"
    row["file"] = str(path)
    row["recovery_tried"] = bool(recover)
    row["wall_time_s"] = _time.perf_counter() - t0 + float((previous or {}).get("wall_time_s") or 0.0)
    return row
