"""Vehicle-sizing MDO study: stage propellant loads and payload sized with the trajectory in one NLP.

The seed two-stage vehicle (problems/seed_two_stage.toml) is re-sized: the propellant load of each stage is a
design variable, its dry mass follows the mass-estimating relation of `mdo_ascent.sizing` (thrust held, so
the burn time to depletion is m_prop / mdot), and the trajectory of `trajectory.build_problem(...,
sizing=True)` is the discipline that must reach the target orbit with those masses. One NLP, one optimizer
(IPOPT), exact totals (analytic partials everywhere; `check_totals` in tests/test_sizing.py):

    max  payload                              (--objective payload, default)
    or   min  lift-off mass, payload fixed    (--objective glom --payload KG)
    over m_prop_stage1, m_prop_stage2, payload, and the trajectory's states, controls and times
    s.t. the trajectory's collocation defects, links, path and terminal constraints
         leftover = m_final - payload - m_dry_stage2 >= reserve          (propellant left at insertion)
         m_liftoff <= F_sl / (twr_min g0)                                 (lift-off thrust-to-weight)

Coupling (the N2 shows it, ``--n2``): sizing -> trajectory: m_liftoff (initial mass), m_drop_<phase> (mass
dropped at staging), t_burn_<engine> (duration of the burn to depletion); trajectory -> sizing: the final mass.

Usage (from the repository root):
    python problems/sizing_study.py [--segments 6] [--objective payload|glom] [--payload KG] [--n2 FILE]
"""
from __future__ import annotations

import argparse
import math
import sys
import time
from pathlib import Path

import numpy as np
import openmdao.api as om

from mdo_ascent import constants as C
from mdo_ascent import trajectory as T
from mdo_ascent.mission import load_mission
from mdo_ascent.sizing import LeftoverComp, StageSizingGroup, seed_stage_mers, sizing_layout

ROOT = Path(__file__).resolve().parents[1]
SEED = ROOT / "problems" / "seed_two_stage.toml"
SIZING = "sizing"
CLOSURE = "closure"

#: default lower limit on the lift-off thrust-to-weight ratio (the baseline seed vehicle has 1.18)
TWR_MIN = 1.15


def sizing_mission(mission, prop_bounds=(0.5, 1.6)):
    """The mission as the sizing study flies it: every burn but the last burns its (single) engine to
    depletion (a fixed duration, which ``build_problem(sizing=True)`` turns into the input
    ``sizing:duration:<phase>``, connected to the sized burn time); the last burn keeps a free duration and
    its engine's propellant is set to the top of its design range, so that the duration bound (depletion
    of the mission's load) never binds: the leftover >= 0 constraint of the sizing model does that job."""
    import dataclasses
    burns = [k for k, ph in enumerate(mission.phases) if ph.kind == "burn"]
    phases = list(mission.phases)
    engines = dict(mission.vehicle.engines)
    for k in burns[:-1]:
        eng = mission.engine(_burn_engine(mission, phases[k].name))
        phases[k] = dataclasses.replace(phases[k], duration=eng.burn_time, duration_min=None, duration_max=None)
    last = _burn_engine(mission, phases[burns[-1]].name)
    engines[last] = dataclasses.replace(engines[last], propellant_mass=prop_bounds[1] * engines[last].propellant_mass)
    return dataclasses.replace(mission, phases=phases,
                               vehicle=dataclasses.replace(mission.vehicle, engines=engines))


def _burn_engine(mission, phase_name):
    """The one engine whose propellant sets the duration of a burn phase."""
    ph = mission.phase(phase_name)
    if len(ph.engines) != 1:
        raise ValueError(f"phase {phase_name!r}: a propellant-set burn needs exactly one engine, got {ph.engines}")
    return ph.engines[0]


def sizing_connections(mission):
    """[(sizing output, trajectory input)] for `trajectory.sizing_inputs` of the (sizing) mission."""
    pid_to_name = {p.pid: p.name for p in T.plan_phases(mission)}
    out = []
    for key in T.sizing_inputs(mission):
        parts = key.split(":")
        if key == "sizing:liftoff_mass":
            out.append(("m_liftoff", key))
        elif parts[1] == "drop_mass":
            out.append((f"m_drop_{pid_to_name[parts[2]]}", key))
        elif parts[1] == "duration":
            out.append((f"t_burn_{_burn_engine(mission, pid_to_name[parts[2]])}", key))
        else:
            raise NotImplementedError(f"sizing input {key!r}: the stage-sizing group has no output for it "
                                      f"(an upper stage's initial mass after a fixed-duration history)")
    return out


#: IPOPT settings of the sizing NLP over the trajectory's (`trajectory.TRAJECTORY_IPOPT`, whose 'acceptable'
#: exit is kept: objective change 1e-6 over 10 iterations). Measured on 4 segments from the baseline
#: trajectory: max payload stops after 254 iterations (14 s) at 6599.16 kg, 0.02 kg from the 367-iteration
#: run with the exit tightened to 1e-8 over 25; min lift-off mass after 123 iterations (7 s) at 166577.8 kg,
#: 42 kg (0.03 %) above the exact-Hessian optimum (hessian='fd-colored': 36 iterations, 293 s), where the
#: tightened exit ran into the 1500-iteration limit. Only the iteration limit is raised.
SIZING_IPOPT = {"max_iter": 1500}


def build_sizing_problem(mission, *, num_segments=6, objective="payload", payload=None, f_prop=None,
                         twr_min=TWR_MIN, reserve=0.0, prop_bounds=(0.5, 1.6), fix_props=False, name=None,
                         setup=True, force_alloc_complex=False, ipopt=None):
    """The coupled sizing + trajectory om.Problem (see the module docstring); set up with the baseline
    vehicle as the starting point when ``setup``.

    fix_props: keep the propellant loads at the mission's (no sizing design variables): with
    objective 'payload' this is the largest payload of the baseline vehicle. ipopt: IPOPT settings over
    `SIZING_IPOPT`."""
    if objective not in ("payload", "glom"):
        raise ValueError(f"objective must be 'payload' or 'glom', got {objective!r}")
    base = mission
    mission = sizing_mission(base, prop_bounds)
    # the sizing objective replaces the trajectory's (maximum final mass): objective=False
    prob = T.build_problem(mission, num_segments=num_segments, setup=False, sizing=True, objective=False,
                           name=name or f"sizing_study_{num_segments}seg")

    stages = seed_stage_mers(base, f_prop)
    drops, kept, fixed_mass, fixed_dry = sizing_layout(base, stages)
    # feed-forward: sizing (masses, burn times) -> trajectory -> closure (propellant left at insertion)
    prob.model.add_subsystem(SIZING, StageSizingGroup(stages=stages, drops=drops, kept=kept, fixed_mass=fixed_mass,
                                                      fixed_dry=fixed_dry, leftover=False))
    prob.model.add_subsystem(CLOSURE, LeftoverComp(kept=kept, fixed_dry=fixed_dry))
    names = list(prob.model._static_subsystems_allprocs)
    prob.model.set_order([SIZING] + [n for n in names if n not in (SIZING, CLOSURE)] + [CLOSURE])
    for src, tgt in sizing_connections(mission):
        prob.model.connect(f"{SIZING}.{src}", tgt)
    m_final, index = T.final_mass_source(prob)        # not [-1]: see T.final_index
    prob.model.connect(m_final, f"{CLOSURE}.m_final", src_indices=[index])
    prob.model.connect(f"{SIZING}.payload", f"{CLOSURE}.payload")
    for k in kept:
        prob.model.connect(f"{SIZING}.m_dry_{k}", f"{CLOSURE}.m_dry_{k}")

    for s in stages if not fix_props else []:
        lo, hi = prop_bounds
        prob.model.add_design_var(f"{SIZING}.m_prop_{s.name}", lower=lo * s.m_prop_ref, upper=hi * s.m_prop_ref,
                                  ref=s.m_prop_ref, units="kg")
    opt = getattr(prob.driver, "opt_settings", None)
    if opt is not None:
        opt.update(SIZING_IPOPT)
        opt.update(ipopt or {})
    prob.model.add_constraint(f"{CLOSURE}.leftover", lower=float(reserve), ref=1e3, units="kg")
    if twr_min and objective == "payload":     # minimising m_liftoff, the upper limit on it cannot bind
        f_sl = sum(e.thrust_vac - e.exit_area * C.P_SL for n, e in mission.vehicle.engines.items()
                   if n in mission.phases[0].engines)
        prob.model.add_constraint(f"{SIZING}.m_liftoff", upper=f_sl / (float(twr_min) * C.G0), ref=1e5, units="kg")
    pay0 = mission.vehicle.payload_mass if payload is None else float(payload)
    if objective == "payload":
        prob.model.add_design_var(f"{SIZING}.payload", lower=0.1 * pay0, upper=10.0 * pay0, ref=1e3, units="kg")
        prob.model.add_objective(f"{SIZING}.payload", scaler=-1e-3)
    else:
        prob.model.add_objective(f"{SIZING}.m_liftoff", ref=1e5)
    prob._sizing = {"stages": stages, "objective": objective, "payload": pay0, "mission": mission, "base": base}
    if setup:
        prob.setup(check=False, force_alloc_complex=force_alloc_complex)
        set_baseline(prob)
    return prob


def set_baseline(prob, guess=None):
    """The baseline vehicle (the mission's propellant loads and payload) and a trajectory guess (automatic,
    or a Solution / timeseries of that vehicle, e.g. `baseline_payload`'s)."""
    for s in prob._sizing["stages"]:
        prob.set_val(f"{SIZING}.m_prop_{s.name}", s.m_prop_ref, units="kg")
    prob.set_val(f"{SIZING}.payload", prob._sizing["payload"], units="kg")
    T.set_initial_guess(prob, prob._sizing["mission"], guess)
    prob.run_model()                    # the sized masses and times into the trajectory inputs


def scaled_violations(prob):
    """{constraint: |violation| per entry} in driver scaling (as IPOPT sees them), 0 where satisfied.

    (``Driver.get_constraint_values(driver_scaling=True, viol=True)`` of OpenMDAO 3.45.1 returns the
    violations unscaled: it copies them before applying the scaling.)"""
    out = {}
    for name, v in prob.driver.get_constraint_values(driver_scaling=False, viol=True).items():
        scaler = prob.driver._cons[name].get("total_scaler")
        out[name] = np.abs(np.ravel(v)) * (1.0 if scaler is None else np.abs(scaler))
    return out


def sizing_summary(prob, mission):
    """Design, lift-off mass and constraint values of a (run) sizing problem, as a dict; ``max_violation``
    is the largest constraint violation in driver scaling (`scaled_violations`), ``worst_constraint`` its name."""
    out = {"payload_kg": float(prob.get_val(f"{SIZING}.payload", units="kg")[0]),
           "m_liftoff_kg": float(prob.get_val(f"{SIZING}.m_liftoff", units="kg")[0]),
           "leftover_kg": float(prob.get_val(f"{CLOSURE}.leftover", units="kg")[0]),
           "m_final_kg": float(prob.get_val(f"{CLOSURE}.m_final", units="kg")[0]), "stages": {}}
    for s in prob._sizing["stages"]:
        out["stages"][s.name] = {"m_prop_kg": float(prob.get_val(f"{SIZING}.m_prop_{s.name}", units="kg")[0]),
                                 "m_dry_kg": float(prob.get_val(f"{SIZING}.m_dry_{s.name}", units="kg")[0]),
                                 "t_burn_s": float(prob.get_val(f"{SIZING}.t_burn_{s.name}", units="s")[0])}
    f_sl = sum(e.thrust_vac - e.exit_area * C.P_SL for n, e in mission.vehicle.engines.items()
               if n in mission.phases[0].engines)
    out["liftoff_twr"] = f_sl / (out["m_liftoff_kg"] * C.G0)
    viol = {k: float(np.max(v)) if v.size else 0.0 for k, v in scaled_violations(prob).items()}
    out["worst_constraint"] = max(viol, key=viol.get)
    out["max_violation"] = viol[out["worst_constraint"]]
    return out


def baseline_payload(mission, *, num_segments=6, name="sizing_baseline", twr_min=TWR_MIN):
    """The largest payload of the baseline vehicle: the sizing NLP with the propellant loads fixed at the
    mission's (``fix_props=True``), from the automatic guess. Returns (payload kg, converged, problem): the
    problem (run) holds the baseline trajectory, a warm start for the sizing run."""
    prob = build_sizing_problem(mission, num_segments=num_segments, fix_props=True, name=name, twr_min=twr_min)
    ok, iters, msg, secs = T.run_problem(prob)
    prob._sizing["run"] = {"converged": ok, "iterations": iters, "message": msg, "seconds": secs}
    return float(prob.get_val(f"{SIZING}.payload", units="kg")[0]), ok, prob


def trajectory_of(prob):
    """The trajectory of a run sizing problem as a Solution (a warm start for another sizing problem)."""
    return T.extract_solution(prob, prob._sizing["mission"], converged=True, nlp_iterations=0)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--mission", default=str(SEED))
    ap.add_argument("--segments", type=int, default=6)
    ap.add_argument("--objective", choices=("payload", "glom"), default="payload")
    ap.add_argument("--payload", type=float, default=None, help="payload for --objective glom (kg)")
    ap.add_argument("--twr-min", type=float, default=TWR_MIN)
    ap.add_argument("--n2", metavar="FILE", default=None, help="write the N2 diagram of the coupled problem")
    args = ap.parse_args(argv)
    mission = load_mission(args.mission)
    t0 = time.perf_counter()
    base = T.solve(mission, grids=[args.segments], simulate=False, name="sizing_study_baseline")
    spare = base.final_mass - T.final_mass_estimate(mission)
    print(f"baseline vehicle: lift-off {mission.vehicle.gross_mass:.1f} kg, payload {mission.vehicle.payload_mass:.1f} kg,"
          f" propellant left at insertion {spare:.1f} kg ({'converged' if base.converged else 'NOT converged'}, "
          f"{base.nlp_iterations} iterations, {time.perf_counter() - t0:.1f} s)")
    prob = build_sizing_problem(mission, num_segments=args.segments, objective=args.objective, payload=args.payload,
                                twr_min=args.twr_min)
    set_baseline(prob, base)
    if args.n2:
        om.n2(prob, outfile=args.n2, show_browser=False, display_in_notebook=False)
        print(f"N2 diagram: {args.n2}")
    ok, iters, msg, secs = T.run_problem(prob)
    s = sizing_summary(prob, mission)
    print(f"sizing optimum ({args.objective}): {'converged' if ok else 'NOT converged'} in {iters} iterations, "
          f"{secs:.1f} s ({msg})")
    print(f"  largest constraint violation (driver scaling) {s['max_violation']:.1e} ({s['worst_constraint']})")
    print(f"  {'':12s} {'baseline':>13s} {'optimum':>13s}")
    rows = [("payload", mission.vehicle.payload_mass, s["payload_kg"]),
            ("lift-off", mission.vehicle.gross_mass, s["m_liftoff_kg"]),
            ("left", spare, s["leftover_kg"])]
    for name, st in s["stages"].items():
        e = mission.vehicle.engines[name]
        rows += [(f"{name} prop", e.propellant_mass, st["m_prop_kg"]), (f"{name} dry", e.dry_mass, st["m_dry_kg"])]
    for label, b, o in rows:
        print(f"  {label:12s} {b:10.1f} kg {o:10.1f} kg")
    for name, st in s["stages"].items():
        print(f"  {name + ' burn':12s} {mission.vehicle.engines[name].burn_time:10.2f} s  {st['t_burn_s']:10.2f} s")
    twr0 = s["liftoff_twr"] * s["m_liftoff_kg"] / mission.vehicle.gross_mass
    print(f"  {'lift-off T/W':12s} {twr0:10.3f}    {s['liftoff_twr']:10.3f}")
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
