"""Dropped stages: every spent stage or booster propagated ballistically with drag from its separation to
the ground (summary.json ``dropped_stages``: what range safety asks first).

A body dropped at the start of a phase (``[[phases]] drop``) leaves at the state of the end of the phase
before, with the mass the solution drops there (dry mass and leftover propellant). It is integrated by
SciPy (RK45, `METHOD`) with the mission's own equations of motion: `simulate._ODEEval` (one for all the
bodies, `_coast_ode`), the `AscentODE` of the mission's physics (gravity model, atmosphere, wind,
aerodynamics) with no engine, its axis kept along the airflow (angle of attack zero: drag only).
Assumption, stated here because range safety will ask: the spent body has the vehicle's reference area and
drag coefficient model (``vehicle.reference_area``, ``cd`` or the aero model at alpha = 0); a tumbling
stage's real ballistic coefficient differs.

`attach_simulation_and_dropped_stages` (what `trajectory.solve` and the ladder run after the last iteration)
propagates the dropped stages in a forked process while this one simulates the optimal controls (`forked.start`:
Linux, outside MPI, with two or more cores; serial elsewhere): the same functions, the same records.

Impact: altitude 0 above the reference sphere. A body still above ground after `MAX_FLIGHT_S` (one that
reached orbit) has no impact point (None) and a note.
"""
from __future__ import annotations

import dataclasses
import math

import numpy as np

from ..flight import flight_quantities
from .plan import plan_phases, wind_profile
from .simulate import _ODEEval, attach_simulation

#: Longest ballistic flight integrated, s (a body still up then is in orbit or on a long arc).
MAX_FLIGHT_S = 3.0 * 3600.0
#: SciPy integrator and tolerances of the ballistic flight (relative; absolute in m and m/s). DOP853 until 24 Dec
#: 2026: rtol 1e-8 moved the seed's stage-1 impact point by 0.05 m from rtol 1e-12, in 2237 right-hand sides;
#: RK45 at 1e-8 by 0.035 m in 1526 (the Kriging drag and the wind are smooth to a few orders only, where an
#: 8th-order step does not pay), at 1e-7 (since the same day) by 0.31 m in 1064; Delta III's three bodies at
#: 1e-7 within 4 cm in 1014 (1368 at 1e-8; `bench/simulate.py`). Decimetres on an impact point whose drag model
#: (the vehicle's C_D and area for a tumbling body) is the uncertainty; the seed's propagation is on the main
#: job's critical path.
METHOD = "RK45"
RTOL, ATOL_R, ATOL_V = 1e-7, 1e-3, 1e-6


def separations(mission, sol):
    """[(name, phase index k, state index i, mass kg)]: the body dropped at the start of phase k leaves from
    the last node of phase k - 1 (index i into sol.timeseries), with the mass the solution drops there."""
    names = np.asarray(sol.timeseries["phase"]).astype(str)
    out = []
    for k, ph in enumerate(mission.phases):
        if k == 0 or not ph.drop:
            continue
        prev = np.flatnonzero(names == mission.phases[k - 1].name)
        if prev.size == 0:
            continue
        mass = sol.phases[k - 1].m_end - sol.phases[k].m_start
        out.append((", ".join(ph.drop), k, int(prev[-1]), float(mass)))
    return out


def _coast(plan):
    """The plan of a body dropped at the start of `plan`'s phase: no engine."""
    return dataclasses.replace(plan, engine=None, kind="coast", mdot=0.0)


def _coast_ode(mission, plan, aero_factory, wind, name, evaluators):
    """The `simulate._ODEEval` of a dropped body: one of `evaluators` (a list of (ODE options, evaluator) that
    it extends) built for the same AscentODE options (`plan.ode_kwargs`: with no engine, those of every phase
    are the same, so all the bodies of a mission share one one-node problem), else a new one."""
    from .plan import ode_kwargs
    key = ode_kwargs(mission, _coast(plan), aero_factory=aero_factory, wind=wind, stability_rates=False)
    for known, f in evaluators:
        if known == key:
            return f
    f = _ODEEval(mission, _coast(plan), aero_factory, wind, name=name)
    evaluators.append((key, f))
    return f


def propagate(mission, plan, t0, r0, v0, mass, *, aero_factory=None, wind=None, max_flight=MAX_FLIGHT_S,
              name="drop", evaluators=None):
    """Integrate one body from (t0, r0, v0) with constant `mass` until it reaches the ground. Returns the
    SciPy result (t, y with rows r, v; ``status`` 1 when the ground was reached). evaluators: a list the
    one-node ODE is taken from or added to (`_coast_ode`; the bodies of one solution share it)."""
    from scipy.integrate import solve_ivp
    f = _coast_ode(mission, plan, aero_factory, wind, name, [] if evaluators is None else evaluators)
    spin = float(mission.planet.omega)
    radius = mission.planet.radius

    def rhs(t, y):
        r, v = y[0:3], y[3:6]
        # the body's axis along its motion through the air (the atmosphere turns with the planet: omega x r)
        air = np.array([v[0] + spin * r[1], v[1] - spin * r[0], v[2]])
        n = math.sqrt(air @ air)
        u = air / n if n > 0.0 else r / math.sqrt(r @ r)
        d = f(np.concatenate([r, v, [mass], u]), np.zeros(3))
        return d[0:6]

    def ground(t, y):
        return math.sqrt(y[0:3] @ y[0:3]) - radius
    ground.terminal, ground.direction = True, -1
    atol = np.array([ATOL_R] * 3 + [ATOL_V] * 3)
    return solve_ivp(rhs, (t0, t0 + max_flight), np.concatenate([r0, v0]), method=METHOD, rtol=RTOL,
                     atol=atol, events=ground, dense_output=False)


def dropped_stages(mission, sol, *, aero_factory=None, wind=None):
    """The ``dropped_stages`` records of a solution: name, phase (dropped at its start), separation time,
    altitude, speed and mass, impact_lat_deg / impact_lon_deg (geodetic, rotating planet), downrange_km
    (from the launch site), t_impact_s; a failure or a body that stays up is said in ``note``."""
    plans = plan_phases(mission)
    wind = wind_profile(mission) if wind is None else wind
    ts = sol.timeseries
    out, evaluators = [], []
    for j, (body, k, i, mass) in enumerate(separations(mission, sol)):
        t0 = float(ts["time"][i])
        r0, v0 = np.asarray(ts["r"][i], float), np.asarray(ts["v"][i], float)
        rec = {"name": body, "dropped_at_start_of": mission.phases[k].name, "t_separation_s": t0,
               "altitude_separation_km": float(math.sqrt(r0 @ r0) - mission.planet.radius) / 1e3,
               "speed_separation_m_s": float(math.sqrt(v0 @ v0)), "mass_kg": mass,
               "impact_lat_deg": None, "impact_lon_deg": None, "downrange_km": None, "t_impact_s": None}
        if mass <= 0.0:
            rec["note"] = "no mass dropped in the solution"
            out.append(rec)
            continue
        try:
            res = propagate(mission, plans[k], t0, r0, v0, mass, aero_factory=aero_factory, wind=wind,
                            name=f"drop_{plans[k].pid}_{j}", evaluators=evaluators)
        except Exception as err:  # noqa: BLE001 - a report, never a lost run
            rec["note"] = f"propagation failed: {type(err).__name__}: {err}"
            out.append(rec)
            continue
        if res.status == 1 and res.t_events[0].size:
            t_i, y_i = float(res.t_events[0][0]), res.y_events[0][0]
            q = flight_quantities({"time": np.array([t_i]), "r": y_i[None, 0:3], "v": y_i[None, 3:6]},
                                  mission.planet, mission.launch)
            rec.update(impact_lat_deg=float(q["lat_deg"][0]), impact_lon_deg=float(q["lon_deg"][0]),
                       downrange_km=float(q["downrange_km"][0]), t_impact_s=t_i,
                       impact_speed_m_s=float(math.sqrt(y_i[3:6] @ y_i[3:6])))
        else:
            rec["note"] = f"still above ground {res.t[-1] - t0:.0f} s after separation (no impact)"
        out.append(rec)
    return out


def attach_dropped_stages(mission, sol, *, aero_factory=None, wind=None):
    """Fill ``sol.extra['dropped_stages']`` (`dropped_stages`); never raises."""
    try:
        sol.extra["dropped_stages"] = dropped_stages(mission, sol, aero_factory=aero_factory, wind=wind)
    except Exception as err:  # noqa: BLE001
        sol.extra["dropped_stages"] = [{"error": f"{type(err).__name__}: {err}"}]
    return sol


def _start_dropped_stages(mission, sol, aero_factory, wind):
    """The `forked.Forked` propagating `sol`'s dropped stages in a forked child (`dropped_stages`), or None
    when there is nothing to propagate or no child can be forked (one core, an MPI rank: `forked.start`)."""
    from .. import forked
    if not forked.fork_safe() or forked.default_workers() < 2 \
            or not any(s[3] > 0.0 for s in separations(mission, sol)):
        return None
    return forked.start(dropped_stages, mission, sol, aero_factory=aero_factory, wind=wind)


def attach_simulation_and_dropped_stages(mission, sol, *, aero_factory=None, wind=None, say=None):
    """`simulate.attach_simulation` and `attach_dropped_stages` on `sol`, the dropped stages propagated in a
    forked process beside the simulation where one may fork (the module docstring); the same records as the
    two calls in turn (tests/test_dropped.py). A child that dies is replaced by the serial propagation."""
    (say or (lambda msg: None))("propagating the dropped stages to the ground")
    job = _start_dropped_stages(mission, sol, aero_factory, wind)
    try:
        attach_simulation(mission, sol, aero_factory=aero_factory, wind=wind, say=say)
    except BaseException:
        if job is not None:
            job.close()
        raise
    if job is None:
        return attach_dropped_stages(mission, sol, aero_factory=aero_factory, wind=wind)
    try:            # the child's records; one that raised or died is propagated here (its error recorded)
        sol.extra["dropped_stages"] = job.result()
    except Exception as err:  # noqa: BLE001 - the records of attach_dropped_stages
        sol.extra["dropped_stages"] = [{"error": f"{type(err).__name__}: {err}"}]
    return sol
