"""The trajectory: one Dymos phase per mission phase, links, constraints, objective, guess, scaling, solve.

``build_problem(mission)`` turns a `mission.Mission` into an `om.Problem` holding a `dymos.Trajectory`:

* one phase per mission phase (burns and coasts), ODE `odes.AscentODE` with the phase's equivalent engine,
  transcription from ``mission.grid`` (Radau by default, Gauss-Lobatto, Birkhoff);
* states r, v, m, u (u the thrust-direction pseudostate), control w = du/dt (seed eqs. 1);
* links (seed eqs. 2): r, v, u continuous; m_end(a) - m_start(b) = mass dropped at the start of b (see
  `plan_phases`: dry mass plus leftover propellant, or a fixed initial mass where that is known);
  time continuous (only where it is not already fixed by the fixed durations before it);
* boundary conditions (seed sec. II.C): launch-site position on the rotating sphere, v0 = omega x r0,
  u0 = local vertical, m0 = gross mass; terminal orbit through `OrbitalElementsComp`;
* path constraints (seed sec. II.D) from ``mission.constraints``; objective: maximise the final mass (eq. 3);
* scaling derived from the mission's magnitudes (`scales`).

``set_initial_guess`` writes an automatic guess (radius and angle interpolated toward the target orbit, so
the guess never passes below ground) or a warm start from a previous `Solution`; ``solve`` runs the mesh
sequence (``mission.grid.num_segments`` then each of ``mission.grid.refine``, each warm started from the
last), integrates the optimal controls explicitly and returns a `solution.Solution`.
"""
from __future__ import annotations

import math
import re
import time as _time
from dataclasses import dataclass

import numpy as np
import openmdao.api as om
import dymos as dm

from . import constants as C
from .components.orbit import elements_from_rv, rv_from_elements
from .components.propulsion import combine_engines
from .drivers.ipopt import make_driver
from .drivers.linear import FeedForwardDirectSolver
from .constraint_report import constraint_table, driver_multipliers
from .flight import events as flight_events, flight_quantities, segment_bounds  # noqa: F401 - segment_bounds: part of this module's API
from .odes import AscentODE
from .solution import PhaseSummary, Solution

TRAJ = "traj"


#: ODE outputs added to every phase's timeseries (states and the control come by themselves).
TIMESERIES_OUTPUTS = ("h", "mach", "alpha", "q", "thrust", "mdot", "v_rel", "airspeed", "rho", "p", "CD",
                      "CL", "a_axial", "a_lateral", "q_alpha", "heat_flux", "u_norm")

#: ODE outputs added to the timeseries of a phase carrying a stability criterion (seed eq. 4).
STABILITY_TIMESERIES_OUTPUTS = ("CL_dot", "alpha_dot", "mach_dot")

_TRANSCRIPTIONS = ("radau", "gauss-lobatto", "birkhoff")


# ----------------------------------------------------------------------------------------------------------
# mission magnitudes
def _phase_id(name):
    """A legal OpenMDAO system name for a mission phase name."""
    s = re.sub(r"\W", "_", str(name))
    return s if s and not s[0].isdigit() else f"p_{s}"


def _pow10(x, how="round"):
    f = {"round": round, "floor": math.floor, "ceil": math.ceil}[how]
    return 10.0 ** f(math.log10(abs(x)))


def vertical_liftoff(mission):
    """Whether u(t0) is the local vertical (seed sec. II.C). ``mission.constraints.vertical_liftoff``
    (default True) turns it off for benchmarks that leave the initial thrust direction free (Delta III)."""
    return bool(getattr(mission.constraints, "vertical_liftoff", True))


def launch_state(mission):
    """(r0, v0, u0) on the rotating sphere: r0 at the launch site, v0 = omega x r0, u0 = r0 / |r0|."""
    site, planet = mission.launch, mission.planet
    rad = planet.radius + site.altitude
    cl = math.cos(site.latitude)
    r0 = rad * np.array([cl * math.cos(site.longitude), cl * math.sin(site.longitude), math.sin(site.latitude)])
    v0 = np.cross([0.0, 0.0, planet.omega], r0)
    return r0, v0, r0 / rad


@dataclass
class PhasePlan:
    """What the builder knows about one mission phase before any optimisation."""
    name: str                 # mission phase name
    pid: str                  # OpenMDAO phase name
    kind: str
    engine: object            # equivalent engine or None
    mdot: float               # kg/s
    drop_mass: float          # kg dropped at the start of this phase (dry mass + nominal leftover propellant)
    m_start: float            # nominal mass at the start (after the drop), kg
    duration: float           # nominal (guess) duration, s
    fixed: bool               # duration fixed
    dur_min: float
    dur_max: float
    t_start: float            # nominal start time, s
    t_fixed: bool             # start time known (all phases before have fixed durations)
    mass_link: str = "drop"   # how m(start) is tied to the previous phase: "drop" (m_end - m_start =
    #                           drop_mass, exact), "fixed" (m_start known exactly: fixed initial value),
    #                           "dry" (drop of the dry mass only: leftover propellant not known), "none"
    drop_dry: float = 0.0     # dry mass of the engines dropped at the start, kg


def plan_phases(mission):
    """Nominal masses, durations, bounds and propellant bookkeeping of each phase (list of PhasePlan).

    An engine dropped at the start of a phase takes its leftover propellant with it (seed eqs. 2 with the
    stage mass m_S = dry mass + what it did not burn). When every phase the engine burned in has a fixed
    duration the leftover is a constant and the link is m_end - m_start = dry + leftover ("drop"); when the
    mass after the drop is known exactly (the engines left on board burned only in fixed-duration phases,
    e.g. an unburnt upper stage) the initial mass is fixed instead ("fixed"); otherwise the dry mass alone
    is dropped ("dry"), which keeps any unburnt propellant on board.
    """
    veh = mission.vehicle
    remaining = {n: e.propellant_mass for n, e in veh.engines.items()}
    exact = {n: True for n in veh.engines}            # burn history only in fixed-duration phases
    attached = list(veh.engines)
    m = veh.gross_mass
    t = 0.0
    t_fixed = True
    plans = []
    for k, ph in enumerate(mission.phases):
        drop_dry = sum(veh.engines[n].dry_mass for n in ph.drop)
        drop = sum(veh.engines[n].dry_mass + remaining[n] for n in ph.drop)
        for n in ph.drop:
            attached.remove(n)
        m -= drop
        if k == 0:
            link = "none"
        elif all(exact[n] for n in ph.drop):
            link = "drop"
        elif all(exact[n] for n in attached):
            link = "fixed"
        else:
            link = "dry"
        if ph.kind == "burn" and ph.engines:
            engs = [veh.engines[n] for n in ph.engines]
            eq = combine_engines(engs)
            mdot = sum(e.mdot for e in engs)
            t_depl = min(remaining[e.name] / e.mdot for e in engs)
        else:
            engs, eq, mdot, t_depl = [], None, 0.0, math.inf
        if ph.duration is not None:
            dur, fixed = float(ph.duration), True
            lo = hi = dur
        else:
            lo = ph.duration_min if ph.duration_min is not None else 0.0
            hi = ph.duration_max if ph.duration_max is not None else t_depl
            if not math.isfinite(hi):
                raise ValueError(f"phase '{ph.name}': a free-duration coast needs 'duration_max'")
            hi = min(hi, t_depl)
            lo = max(lo, min(1.0, 0.1 * hi))
            dur, fixed = max(lo, 0.95 * hi), False
        for e in engs:
            remaining[e.name] = max(remaining[e.name] - e.mdot * dur, 0.0)
            exact[e.name] = exact[e.name] and fixed
        plans.append(PhasePlan(ph.name, _phase_id(ph.name), ph.kind, eq, mdot, drop, m, dur, fixed, lo, hi,
                               t, t_fixed, link, drop_dry))
        m -= mdot * dur
        t += dur
        t_fixed = t_fixed and fixed
    return plans


def final_mass_estimate(mission):
    """Payload plus the dry mass of every engine never dropped: the order of magnitude of m(t_f)."""
    veh = mission.vehicle
    dropped = {n for ph in mission.phases for n in ph.drop}
    return veh.payload_mass + sum(e.dry_mass for n, e in veh.engines.items() if n not in dropped)


def target_radius_speed(mission):
    """A representative radius and speed of the target orbit (circular radius, or perigee)."""
    tg, mu = mission.target, mission.planet.mu
    if tg.kind == "circular":
        rad = mission.planet.radius + tg.altitude
        return rad, math.sqrt(mu / rad)
    a = tg.a
    e = tg.e or 0.0
    rp = a * (1.0 - e)
    return rp, math.sqrt(mu * (1.0 + e) / rp)


def scales(mission, plans=None):
    """Reference values (driver scaling) derived from the mission's magnitudes."""
    plans = plans or plan_phases(mission)
    rad, speed = target_radius_speed(mission)
    t_total = sum(p.duration for p in plans)
    drops = [p.drop_mass for p in plans if p.drop_mass > 0.0]
    return {
        "r": mission.planet.radius,
        "v": 0.1 * _pow10(speed, "round"),             # 1e3 m/s for LEO and GTO
        "w": _pow10(0.5 * math.pi / t_total, "ceil"),
        "t": _pow10(t_total / len(plans), "floor"),
        "objective": -_pow10(final_mass_estimate(mission), "round"),
        "drop": _pow10(min(drops), "floor") if drops else 1.0,
        "h_vec": rad * speed,
        "radius": rad,
        "speed": speed,
    }


# ----------------------------------------------------------------------------------------------------------
# terminal conditions
def target_vectors(mission):
    """Target angular-momentum and eccentricity vectors for an 'elements' target with a, e, i, raan, argp."""
    tg, mu = mission.target, mission.planet.mu
    p = tg.a * (1.0 - tg.e ** 2)
    si, ci = math.sin(tg.i), math.cos(tg.i)
    h_vec = math.sqrt(mu * p) * np.array([si * math.sin(tg.raan), -si * math.cos(tg.raan), ci])
    r, v = rv_from_elements(tg.a, tg.e, tg.i, tg.raan, tg.argp, 0.0, mu=mu)   # at perigee: e_vec || r
    e_vec = tg.e * r / np.sqrt(np.sum(r * r))
    return h_vec, e_vec


def _add_terminal_constraints(phase, mission, sc):
    """Terminal orbit (seed sec. II.C): a well-posed subset of conditions for the given target."""
    tg, mu = mission.target, mission.planet.mu
    if tg.kind == "circular":
        rad = mission.planet.radius + tg.altitude
        phase.add_boundary_constraint("r_mag", loc="final", equals=rad, ref=rad)
        phase.add_boundary_constraint("fpa", loc="final", equals=0.0, ref=1.0)
        if tg.raan is not None and tg.i is not None:
            si, ci = math.sin(tg.i), math.cos(tg.i)
            hmag = math.sqrt(mu * rad)
            h_t = hmag * np.array([si * math.sin(tg.raan), -si * math.cos(tg.raan), ci])
            phase.add_boundary_constraint("h_vec", loc="final", equals=h_t, ref=hmag, shape=(3,))
        else:
            phase.add_boundary_constraint("v_mag", loc="final", equals=math.sqrt(mu / rad),
                                          ref=math.sqrt(mu / rad))
            if tg.i is not None:
                phase.add_boundary_constraint("i", loc="final", equals=tg.i, ref=1.0)
        return
    if tg.kind != "elements":
        raise ValueError(f"target.kind must be 'elements' or 'circular', got {tg.kind!r}")
    if None not in (tg.a, tg.e, tg.i, tg.raan, tg.argp) and tg.e > 0.0:
        h_t, e_t = target_vectors(mission)
        phase.add_boundary_constraint("h_vec", loc="final", equals=h_t, ref=float(np.sqrt(h_t @ h_t)),
                                      shape=(3,))
        keep = [k for k in range(3) if k != int(np.argmax(np.abs(h_t)))]   # h . e = 0 fixes the third
        phase.add_boundary_constraint("e_vec", loc="final", indices=keep, equals=e_t[keep], ref=1.0,
                                      shape=(3,))
        return
    # a subset of the classical elements, constrained one by one
    rad, _ = target_radius_speed(mission) if tg.a is not None else (mission.planet.radius, 0.0)
    if tg.a is not None:
        phase.add_boundary_constraint("a", loc="final", equals=tg.a, ref=tg.a)
    if tg.e is not None:
        if tg.e == 0.0:
            phase.add_boundary_constraint("fpa", loc="final", equals=0.0, ref=1.0)
            if tg.a is not None:
                phase.add_boundary_constraint("r_mag", loc="final", equals=tg.a, ref=tg.a)
        else:
            phase.add_boundary_constraint("e", loc="final", equals=tg.e, ref=1.0)
    if tg.i is not None:
        phase.add_boundary_constraint("i", loc="final", equals=tg.i, ref=1.0)
    if tg.raan is not None:
        phase.add_boundary_constraint("raan", loc="final", equals=tg.raan, ref=1.0)
    if tg.argp is not None and (tg.e or 0.0) > 0.0:
        phase.add_boundary_constraint("argp", loc="final", equals=tg.argp, ref=1.0)


# ----------------------------------------------------------------------------------------------------------
# building
def make_transcription(grid, nseg):
    """The Dymos transcription of `grid` (mission.Grid) with `nseg` segments (Birkhoff: nseg * order + 1 nodes)."""
    kind = grid.transcription.lower()
    if kind == "radau":
        return dm.Radau(num_segments=nseg, order=grid.order, compressed=True)
    if kind == "gauss-lobatto":
        order = grid.order if grid.order % 2 == 1 else grid.order + 1
        return dm.GaussLobatto(num_segments=nseg, order=order, compressed=True)
    if kind == "birkhoff":
        return dm.Birkhoff(num_nodes=nseg * grid.order + 1)
    raise ValueError(f"grid.transcription must be one of {_TRANSCRIPTIONS}, got {grid.transcription!r}")


def wind_profile(mission):
    """The WindProfile of the mission (None when physics.wind is off)."""
    if not mission.physics.wind:
        return None
    from .components.wind import TableWindProfile, representative_profile
    if mission.wind.file:
        return TableWindProfile.from_csv(mission.wind.file, convention=mission.wind.direction_convention)
    return representative_profile(convention=mission.wind.direction_convention)


def ode_kwargs(mission, plan, *, orbit=False, aero_factory=None, wind=None, stability_rates=None):
    """The AscentODE options of one phase (``stability_rates`` None: on where the phase carries a
    stability criterion, `stability_criteria`)."""
    if stability_rates is None:
        stability_rates = plan.name in stability_criteria(mission)
    return dict(physics=mission.physics, planet=mission.planet, engine=plan.engine,
                reference_area=float(mission.vehicle.reference_area), cd=float(mission.vehicle.cd),
                nose_radius=float(mission.vehicle.nose_radius), atmosphere=mission.atmosphere,
                msis=mission.msis, launch=mission.launch, wind_profile=wind, aero_factory=aero_factory,
                orbit=orbit, stability_rates=bool(stability_rates))


def stability_criteria(mission, plans=None):
    """{mission phase name: [mission.Stability, ...]} of ``mission.constraints.stability`` (seed eq. 4).

    Raises ValueError for a criterion on a phase that does not exist or does not burn (W divides by the
    thrust)."""
    out = {}
    crit = getattr(mission.constraints, "stability", None) or []
    if not crit:
        return out
    kinds = {p.name: (p.kind, p.engine) for p in (plans or plan_phases(mission))}
    for s in crit:
        if s.phase not in kinds:
            raise ValueError(f"constraints.stability: phase {s.phase!r} is not a phase of the mission "
                             f"({sorted(kinds)})")
        kind, eng = kinds[s.phase]
        if kind != "burn" or eng is None or eng.thrust == 0.0:
            raise ValueError(f"constraints.stability: phase {s.phase!r} is not a burn (W divides by the thrust)")
        out.setdefault(s.phase, []).append(s)
    return out


def _stability_name(pid, j, count):
    return f"stability_{pid}" if count == 1 else f"stability_{pid}_{j}"


def _add_stability(prob, plans, phases, mission, stab):
    """One `StabilityComp` per criterion after the trajectory, fed from the phase's timeseries (time, q,
    CL_dot, thrust: all nodes of the phase), and the constraint W <= w_max at every node. Returns
    [(system name, mission phase name, Stability)]."""
    from .components.stability import StabilityComp
    added = []
    area = float(mission.vehicle.reference_area)
    for plan in plans:
        crit = stab.get(plan.name, [])
        nn = phases[plan.pid].options["transcription"].grid_data.num_nodes
        for j, s in enumerate(crit):
            sname = _stability_name(plan.pid, j, len(crit))
            prob.model.add_subsystem(sname, StabilityComp(num_nodes=nn, tau=float(s.tau), reference_area=area,
                                                          delta_max=float(s.delta_max),
                                                          lcp_over_lg=float(s.lcp_over_lg)))
            for var in ("time", "q", "CL_dot", "thrust"):
                prob.model.connect(f"{TRAJ}.{plan.pid}.timeseries.{var}", f"{sname}.{var}")
            prob.model.add_constraint(f"{sname}.W", upper=float(s.w_max), ref=float(s.w_max))
            added.append((sname, plan.name, s))
    return added


def _problem_name(mission, nseg):
    return f"{_phase_id(mission.name).lower()}_{nseg}seg"


_ISSUED_NAMES = {}


def unique_problem_name(name):
    """`name` the first time this process asks for it, then ``name_2``, ``name_3``, ...: problem names are
    deterministic (the same script gives the same names) and never collide (OpenMDAO warns on a repeat)."""
    k = _ISSUED_NAMES.get(name, 0) + 1
    _ISSUED_NAMES[name] = k
    return name if k == 1 else f"{name}_{k}"


def openmdao_work_dir():
    """Where OpenMDAO's ``<problem name>_out`` folders go: ``$OPENMDAO_WORKDIR`` if set, else a per-user folder
    in the system's temporary directory (never the user's current directory)."""
    import os
    import tempfile
    env = os.environ.get("OPENMDAO_WORKDIR")
    if env:
        return env
    uid = os.getuid() if hasattr(os, "getuid") else "user"
    return os.path.join(tempfile.gettempdir(), f"mdo_ascent-openmdao-{uid}")


def new_problem(name, cls=None, **kwargs):
    """An om.Problem (or `cls`) with a `unique_problem_name`, reports off and `openmdao_work_dir`."""
    return (cls or om.Problem)(name=unique_problem_name(name), reports=False, work_dir=openmdao_work_dir(),
                               **kwargs)


class AscentProblem(om.Problem):
    """The om.Problem `build_problem` returns: ``setup()`` also writes the automatic initial guess
    (`set_initial_guess`) when none has been set, so a problem built with ``setup=False`` (to add an outer
    model first) runs as it is after ``prob.setup()``."""

    def setup(self, *args, **kwargs):
        out = super().setup(*args, **kwargs)
        meta = getattr(self, "_mdo_ascent", None)
        if meta is not None and meta.get("guess") is None:
            set_initial_guess(self, meta["mission"])
        return out


def build_problem(mission, *, num_segments=None, setup=True, name=None, aero_factory=None, driver=True,
                  wind=None, sizing=False, objective=True):
    """The `om.Problem` of `mission`: a Dymos trajectory with one phase per mission phase.

    num_segments overrides ``mission.grid.num_segments`` (per-phase values in ``mission.grid.segments``
    still apply, scaled by the same factor). With ``setup`` the problem is set up and holds the automatic
    initial guess. ``aero_factory(num_nodes)`` replaces the aerodynamics (Kriging surfaces); ``wind`` (a
    `WindProfile`) replaces the mission's wind table when physics.wind is on.
    The problem's ``name`` defaults to ``<mission>_<n>seg`` (``_2``, ``_3``, ... when the process has built one
    of that name already: `unique_problem_name`); OpenMDAO's ``<name>_out`` folder, if any, goes to
    `openmdao_work_dir`, never the current directory.

    With ``setup=False`` the returned `AscentProblem` writes the automatic guess in its own ``setup()``: add an
    outer model, call ``prob.setup()`` and it runs as it is (docs/user-guide.md, "Your own vehicle").

    Stability criteria (``mission.constraints.stability``, seed eq. 4): the phase's ODE computes dC_L/dt
    (``AscentODE(stability_rates=True)``), a `StabilityComp` named ``stability_<phase>`` (``_<j>`` when a
    phase has several) after the trajectory takes the phase's timeseries, and ``W <= w_max`` is a
    constraint at every node of the phase.

    ``sizing=True`` (for an outer vehicle-sizing model; default False) turns the mass and burn-time numbers
    of the mission into connectable inputs of the model (promoted top-level names; default values from
    the mission, `sizing_inputs` lists them):

    * ``sizing:liftoff_mass`` (kg): the initial mass of the first phase (Dymos ``input_initial``);
    * ``sizing:drop_mass:<phase>`` (kg), for every phase whose start drops an engine and whose dropped mass
      is a constant of the mission ('drop' and 'dry' links of `plan_phases`): the link m_end(a) - m_start(b) = drop becomes
      the constraint ``mass_drop_<phase>.gap = m_end(a) - m_start(b) - drop = 0``;
    * ``sizing:initial_mass:<phase>`` (kg), for a phase whose mass after the drop is known ('fixed' link:
      the upper stages' loaded mass): its initial mass (``input_initial``);
    * ``sizing:duration:<phase>`` (s), for every fixed-duration burn (a burn time set by its propellant,
      ``input_duration``); the start times of the phases after it become design variables with time
      linkage constraints.

    ``objective=False`` leaves the objective out (maximum final mass by default), for an outer model that
    brings its own (``prob.model.add_objective``): the payload recipe of docs/user-guide.md, with
    `final_mass_source` for the final mass.

    Free-duration burns stay design variables within the mission's bounds. The totals of the objective and
    constraints with respect to these inputs are exact (analytic), so an outer model (propellant loads ->
    masses and burn times) can be connected to them.
    """
    grid = mission.grid
    nseg_base = grid.num_segments if num_segments is None else int(num_segments)
    factor = nseg_base / grid.num_segments
    plans = plan_phases(mission)
    sc = scales(mission, plans)
    cons = mission.constraints
    wind = wind_profile(mission) if wind is None else wind
    stab = stability_criteria(mission, plans)

    prob = new_problem(name or _problem_name(mission, nseg_base), cls=AscentProblem)
    traj = dm.Trajectory()
    prob.model.add_subsystem(TRAJ, traj)
    r0, v0, u0 = launch_state(mission)
    n = len(plans)
    phases = {}

    for k, plan in enumerate(plans):
        last = k == n - 1
        nseg = mission.grid.segments.get(plan.name)
        nseg = max(1, int(round(nseg * factor))) if nseg is not None else nseg_base
        phase = dm.Phase(ode_class=AscentODE,
                         ode_init_kwargs=ode_kwargs(mission, plan, orbit=last, aero_factory=aero_factory,
                                                    wind=wind),
                         transcription=make_transcription(grid, nseg))
        traj.add_phase(plan.pid, phase)
        phases[plan.pid] = phase
        if sizing:
            # the connected initial values are feed-forward (StateIndependentsComp sets them in its
            # solve_nonlinear): no Newton solver on the phase, the model's DirectSolver does the derivatives
            phase.options["auto_solvers"] = False

        t_kw = dict(units="s")         # refs only where the time is a design variable (Dymos warns otherwise)
        if plan.t_fixed and not (sizing and _sized_time(plans, k)):
            t_kw.update(fix_initial=True, initial_val=plan.t_start)
        else:
            t_kw.update(fix_initial=False, initial_bounds=(0.0, 10.0 * sum(p.dur_max for p in plans)),
                        initial_ref=sc["t"])
        if sizing and _sized_duration(plan):
            t_kw.update(fix_duration=False, input_duration=True)
        elif plan.fixed:
            t_kw.update(fix_duration=True, duration_val=plan.duration)
        else:
            t_kw.update(fix_duration=False, duration_bounds=(plan.dur_min, plan.dur_max), duration_ref=sc["t"])
        phase.set_time_options(**t_kw)

        first = k == 0
        phase.add_state("r", shape=(3,), units="m", rate_source="r_dot", targets=["r"], fix_initial=first,
                        ref=sc["r"], defect_ref=sc["r"])
        phase.add_state("v", shape=(3,), units="m/s", rate_source="v_dot", targets=["v"], fix_initial=first,
                        ref=sc["v"], defect_ref=sc["v"])
        m_given = first or plan.mass_link == "fixed"
        phase.add_state("m", units="kg", rate_source="m_dot", targets=["m"],
                        fix_initial=m_given and not sizing, input_initial=m_given and sizing,
                        ref=plan.m_start, defect_ref=plan.m_start, lower=0.1 * mission.vehicle.payload_mass,
                        upper=1.5 * plan.m_start)
        phase.add_state("u", shape=(3,), units=None, rate_source="u_dot", targets=["u"], fix_initial=False,
                        ref=1.0, defect_ref=1.0, lower=-1.5, upper=1.5)
        phase.add_control("w", shape=(3,), units="1/s", targets=["w"], opt=True, ref=sc["w"],
                          lower=-100.0 * sc["w"], upper=100.0 * sc["w"], continuity=True,
                          rate_continuity=False)

        if first and vertical_liftoff(mission):
            # u0 = local vertical: two components fixed, the third follows from |u| = 1 (fixing all three
            # would leave the path constraint |u| = 1 at the first node with an empty Jacobian row)
            keep = [j for j in range(3) if j != int(np.argmax(np.abs(u0)))]
            phase.add_boundary_constraint("u", loc="initial", indices=keep, equals=u0[keep], ref=1.0)
        # path constraints (seed sec. II.D)
        phase.add_path_constraint("u_norm", equals=1.0, ref=1.0)
        if cons.min_altitude is not None:
            lower = cons.min_altitude
            if mission.launch.altitude <= lower + 1.0 and first:
                lower = mission.launch.altitude - 10.0        # the fixed lift-off point sits on the bound
            phase.add_path_constraint("h", lower=lower, ref=1.0e4)
        for var, lim, units in (("a_axial", cons.max_axial_accel, "m/s**2"),
                                ("a_lateral", cons.max_lateral_accel, "m/s**2"),
                                ("q", cons.max_q, "Pa"), ("q_alpha", cons.max_q_alpha, "Pa*rad"),
                                ("heat_flux", cons.max_heat_flux, "W/m**2")):
            if lim is not None:
                phase.add_path_constraint(var, upper=lim, ref=lim, units=units)
        if plan.name in cons.burnout_alpha_max:
            phase.add_boundary_constraint("alpha", loc="final", upper=cons.burnout_alpha_max[plan.name],
                                          ref=1.0)
        if cons.w_zero_at_burnout and plan.kind == "burn":
            phase.add_boundary_constraint("w", loc="final", equals=np.zeros(3), ref=sc["w"])

        for out in TIMESERIES_OUTPUTS:
            phase.add_timeseries_output(out)
        if plan.name in stab:
            for out in STABILITY_TIMESERIES_OUTPUTS:
                phase.add_timeseries_output(out)
        if last:
            for out in ("a", "e", "i", "raan", "argp", "ta", "r_mag", "v_mag", "fpa"):
                phase.add_timeseries_output(out)
            _add_terminal_constraints(phase, mission, sc)
            if objective:
                phase.add_objective("m", loc="final", ref=sc["objective"])

    # links (seed eqs. 2)
    for a, b in zip(plans[:-1], plans[1:]):
        for var, ref in (("r", sc["r"]), ("v", sc["v"]), ("u", 1.0)):
            traj.add_linkage_constraint(a.pid, b.pid, var, var, ref=ref)
        if b.mass_link in ("drop", "dry"):
            drop = b.drop_mass if b.mass_link == "drop" else b.drop_dry
            if sizing and _drops_mass(mission, b):
                _add_sized_drop(prob, a, b, drop, sc, final_index(phases[a.pid]))
            else:
                traj.add_linkage_constraint(a.pid, b.pid, "m", "m", ref=sc["drop"], equals=drop)
        if not b.t_fixed or (sizing and _sized_time(plans, plans.index(b))):
            # (with sizing, a start time after an input duration is a design variable linked by this
            # constraint: a connected link, Dymos input_initial, gave zero derivatives across the phases)
            traj.add_linkage_constraint(a.pid, b.pid, "time", "time", ref=sc["t"])
    if sizing:
        _promote_sizing_inputs(prob, plans, mission)

    stability = _add_stability(prob, plans, phases, mission, stab)
    # One sparse LU of the assembled model Jacobian per linearisation, then one triangular solve per color:
    # measured 3-4x faster totals than LinearRunOnce's block Gauss-Seidel sweeps (seed, 4 segments, 40
    # iterations: 3.2 s instead of 10.0 s of totals).
    prob.model.options["assembled_jac_type"] = "csc"
    prob.model.linear_solver = FeedForwardDirectSolver()

    if driver:
        # W rows are dense over the phase (fwd coloring: every column of the phase its own color) and a free
        # duration is a dense column (rev: every row its own color): only a bidirectional coloring is cheap.
        # The driver's 'fast' coloring finds one (dense rows in reverse, the rest forward; seed, 6 segments:
        # 45 solves, 0.8 s) where OpenMDAO's (53 solves) took 3.2 s.
        prob.driver = _make_driver(mission)

    if setup:
        prob.setup(check=False)
        set_initial_guess(prob, mission)
    prob._mdo_ascent = {"mission": mission, "plans": plans, "scales": sc, "r0": r0, "v0": v0, "u0": u0,
                        "objective_ref": sc["objective"],
                        "final_mass": (f"{TRAJ}.{plans[-1].pid}.timeseries.m", final_index(phases[plans[-1].pid])),
                        "aero_factory": aero_factory, "wind": wind, "stability": stability, "sizing": bool(sizing)}
    return prob


# ----------------------------------------------------------------------------------------------------------
# sizing hooks
def _sized_duration(plan):
    """A fixed-duration burn: its duration is an input with sizing=True."""
    return plan.fixed and plan.kind == "burn" and plan.mdot > 0.0


def _sized_time(plans, k):
    """Whether the start time of phase k follows an input duration (some earlier phase's is one)."""
    return any(_sized_duration(p) for p in plans[:k])


def _drops_mass(mission, plan):
    """Whether the mission phase of `plan` drops an engine at its start."""
    return any(ph.name == plan.name and ph.drop for ph in mission.phases)


def sizing_inputs(mission):
    """{promoted input name: (value, units, description)} of ``build_problem(mission, sizing=True)``."""
    plans = plan_phases(mission)
    out = {"sizing:liftoff_mass": (mission.vehicle.gross_mass, "kg", f"initial mass of phase {plans[0].name!r}")}
    for p in plans[1:]:
        if p.mass_link in ("drop", "dry") and not _drops_mass(mission, p):
            continue
        if p.mass_link == "drop":
            out[f"sizing:drop_mass:{p.pid}"] = (p.drop_mass, "kg", f"mass dropped at the start of {p.name!r} "
                                                                   "(dry mass and leftover propellant)")
        elif p.mass_link == "dry":
            out[f"sizing:drop_mass:{p.pid}"] = (p.drop_dry, "kg", f"dry mass dropped at the start of {p.name!r}")
        elif p.mass_link == "fixed":
            out[f"sizing:initial_mass:{p.pid}"] = (p.m_start, "kg", f"initial mass of {p.name!r} after the drop")
    for p in plans:
        if _sized_duration(p):
            out[f"sizing:duration:{p.pid}"] = (p.duration, "s", f"burn time of {p.name!r}")
    return out


def final_mass_source(prob):
    """(output path, index) of the final mass (kg) of a problem built by `build_problem`: for
    ``prob.model.add_constraint(path, indices=[index], ...)`` or ``prob.get_val(path)[index]``."""
    return prob._mdo_ascent["final_mass"]


def final_index(phase):
    """Index of the last node of a phase's timeseries (non-negative: a connection with src_indices=[-1]
    from a timeseries output gives wrong derivatives of the total Jacobian in OpenMDAO 3.45.1, measured:
    they land on the last entry of the wrong design variable, the velocity states)."""
    return int(phase.options["transcription"].grid_data.num_nodes) - 1


def _add_sized_drop(prob, a, b, drop, sc, i_end):
    """gap = m_end(a) - m_start(b) - drop = 0 with drop the input ``sizing:drop_mass:<b>``; i_end the index
    of the last node of phase a (`final_index`)."""
    cname = f"mass_drop_{b.pid}"
    prob.model.add_subsystem(cname, om.ExecComp("gap = m_end - m_start - drop",
                                                gap={"units": "kg", "val": 0.0},
                                                m_end={"units": "kg", "val": a.m_start},
                                                m_start={"units": "kg", "val": b.m_start},
                                                drop={"units": "kg", "val": drop},
                                                has_diag_partials=True),
                             promotes_inputs=[("drop", f"sizing:drop_mass:{b.pid}")])
    prob.model.connect(f"{TRAJ}.{a.pid}.timeseries.m", f"{cname}.m_end", src_indices=[i_end])
    prob.model.connect(f"{TRAJ}.{b.pid}.timeseries.m", f"{cname}.m_start", src_indices=[0])
    prob.model.add_constraint(f"{cname}.gap", equals=0.0, ref=sc["drop"])


def _promote_sizing_inputs(prob, plans, mission):
    """Promote the trajectory's sizing inputs to their top-level names, with the mission's values."""
    names = sizing_inputs(mission)
    pairs = [(f"{plans[0].pid}.initial_states:m", "sizing:liftoff_mass")]
    for p in plans[1:]:
        if p.mass_link == "fixed":
            pairs.append((f"{p.pid}.initial_states:m", f"sizing:initial_mass:{p.pid}"))
    for p in plans:
        if _sized_duration(p):
            pairs.append((f"{p.pid}.t_duration", f"sizing:duration:{p.pid}"))
    prob.model.promotes(TRAJ, inputs=pairs)
    for key, (val, units, _) in names.items():
        prob.model.set_input_defaults(key, val=val, units=units)


#: IPOPT settings of the trajectory (mission.optimizer.options override them). With L-BFGS the optimum is
#: found early and the dual infeasibility then stalls, noisy, for hundreds of iterations (measured-notes);
#: the 'acceptable' exit is therefore: the driver-scaled constraints satisfied to 10 tol (1e-5: 65 m in
#: radius, 6e-4 deg in inclination), complementarity 1e-4, and the objective changing by less than 1e-6
#: (relative; 0.01 kg on 1e4 kg) over 5 consecutive iterations, whatever the dual infeasibility.
#: Measured: the seed two-stage vehicle (10 segments) stops after 358 iterations at 9921.985 kg with
#: 185.0000 km, e 2e-14, where the default criteria ran 500 iterations without stopping. 5 rather than 10
#: consecutive iterations, measured over ensembles of 8 runs (the guess perturbed by 1e-7, relative: the
#: iteration count is chaotic, single runs prove nothing): mean iterations Delta III 5 seg 141 vs 176,
#: 10 seg 123 vs 170, seed 6 seg 127 vs 242 (one of the 8 runs with 10 hit max_iter 500); final masses in
#: the same spread (Delta III 5 seg 7529.671-7529.677 vs 7529.675-7529.678 kg; seed 9911.71-9912.47 vs
#: 9910.73-9912.46 kg).
TRAJECTORY_IPOPT = {
    "acceptable_tol": 1e10,
    "acceptable_dual_inf_tol": 1e10,
    "acceptable_obj_change_tol": 1e-6,
    "acceptable_iter": 5,
    "acceptable_compl_inf_tol": 1e-4,
}


#: IPOPT's initial barrier parameter for a warm-started solve.
WARM_MU_INIT = 1e-6


def _make_driver(mission):
    opt = mission.optimizer
    name = opt.name.lower()
    if name == "ipopt":
        settings = dict(TRAJECTORY_IPOPT)
        settings.update({"max_iter": int(opt.max_iter), "tol": float(opt.tol), "print_level": int(opt.print_level),
                         "acceptable_constr_viol_tol": 10.0 * float(opt.tol)})
        settings.update(opt.options)
        hessian = settings.pop("hessian", "limited-memory")     # a driver option, not an IPOPT one
        drv = make_driver("ipopt", opt_settings=settings, hessian=hessian)
        drv.options["print_results"] = opt.print_level > 0
        return drv
    if name == "slsqp":
        return make_driver("slsqp", maxiter=int(opt.max_iter), tol=float(opt.tol), disp=opt.print_level > 0)
    return make_driver(opt.name, opt_settings=dict(opt.options))


# ----------------------------------------------------------------------------------------------------------
# initial guess
def _phase(prob, pid):
    return prob.model._get_subsystem(f"{TRAJ}.phases.{pid}")


def _orbit_plane(mission, r0_hat):
    """Unit normal of the target orbit plane (given RAAN, or the ascending pass over the launch site)."""
    tg = mission.target
    inc = tg.i if tg.i is not None else abs(mission.launch.latitude)
    if tg.raan is not None:
        si = math.sin(inc)
        return np.array([si * math.sin(tg.raan), -si * math.cos(tg.raan), math.cos(inc)])
    lat = mission.launch.latitude
    east = np.cross([0.0, 0.0, 1.0], r0_hat)
    east /= np.sqrt(east @ east)
    north = np.cross(r0_hat, east)
    s_az = np.clip(math.cos(inc) / max(math.cos(lat), 1e-9), -1.0, 1.0)
    az = math.asin(s_az)
    direction = math.sin(az) * east + math.cos(az) * north
    hh = np.cross(r0_hat, direction)
    return hh / np.sqrt(hh @ hh)


def _insertion(mission, theta, p1, p2, h_hat):
    """(r_f, v_f) on the target orbit at in-plane angle theta from p1 (toward p2)."""
    tg, mu = mission.target, mission.planet.mu
    d = math.cos(theta) * p1 + math.sin(theta) * p2
    t_dir = np.cross(h_hat, d)
    if tg.kind == "circular" or tg.a is None:
        rad = mission.planet.radius + (tg.altitude if tg.altitude is not None else 200e3)
        return rad * d, math.sqrt(mu / rad) * t_dir
    e = tg.e or 0.0
    inc = tg.i if tg.i is not None else math.acos(np.clip(h_hat[2], -1, 1))
    node = np.cross([0.0, 0.0, 1.0], h_hat)
    if node @ node < 1e-12:
        node = p1.copy()
    node /= np.sqrt(node @ node)
    raan = math.atan2(node[1], node[0])
    arg_lat = math.atan2(np.cross(node, d) @ h_hat, node @ d)
    argp = tg.argp if tg.argp is not None else arg_lat          # free argp: insert at perigee
    r, v = rv_from_elements(tg.a, e, inc, raan, argp, arg_lat - argp, mu=mu)
    return np.asarray(r), np.asarray(v)


def automatic_guess(mission, plans=None, n=801):
    """A trajectory guess (dict of time, r, v, m, u, w arrays) that stays above ground.

    Radius and in-plane angle are interpolated from the launch site toward an insertion point on the
    target orbit (never the Cartesian components: a straight line cuts ~300 km below the surface, where the
    exponential density explodes), r(tau) = R0 + (R_f - R0)(1 - (1 - tau)^2), angle = theta_f tau^2 with the
    downrange angle theta_f = v_f T / (2 R_f) (the horizontal speed reaches v_f at burnout). The velocity is
    dr/dt blended to v0 at lift-off and to the target-orbit velocity at insertion; u turns from the local
    vertical to the velocity direction; w = du/dt; m is exact (constant mass flow per phase).
    """
    plans = plans or plan_phases(mission)
    r0, v0, u0 = launch_state(mission)
    r0_hat = u0
    t_total = sum(p.duration for p in plans)
    h_hat = _orbit_plane(mission, r0_hat)
    off = r0_hat @ h_hat
    p1 = r0_hat - off * h_hat
    p1 /= np.sqrt(p1 @ p1)
    p2 = np.cross(h_hat, p1)
    rad_f, speed_f = target_radius_speed(mission)
    theta = speed_f * t_total / (2.0 * rad_f)
    for _ in range(5):                                   # fixed point on the insertion radius and speed
        r_f, v_f = _insertion(mission, theta, p1, p2, h_hat)
        rad_f = float(np.sqrt(r_f @ r_f))
        v_h = float(np.sqrt(np.sum(np.cross(r_f / rad_f, v_f) ** 2)))
        theta = v_h * t_total / (2.0 * rad_f)
    r_f, v_f = _insertion(mission, theta, p1, p2, h_hat)
    rad_f = float(np.sqrt(r_f @ r_f))

    t = np.linspace(0.0, t_total, n)
    tau = t / t_total
    rad0 = float(np.sqrt(r0 @ r0))
    rad = rad0 + (rad_f - rad0) * (1.0 - (1.0 - tau) ** 2)
    ang = theta * tau ** 2
    k = off / math.sqrt(max(1.0 - off * off, 1e-12))
    d = (np.cos(ang)[:, None] * p1 + np.sin(ang)[:, None] * p2 + (k * (1.0 - tau) ** 2)[:, None] * h_hat)
    d /= np.sqrt(np.sum(d * d, axis=1))[:, None]
    r = rad[:, None] * d
    rdot = np.gradient(r, t, axis=0, edge_order=2)
    v = rdot + ((1.0 - tau) ** 2)[:, None] * (v0 - rdot[0]) + (tau ** 2)[:, None] * (v_f - rdot[-1])
    v_hat = v / np.sqrt(np.sum(v * v, axis=1))[:, None]
    b = (1.0 - (1.0 - tau) ** 2)[:, None]
    u = (1.0 - b) * d + b * v_hat
    u /= np.sqrt(np.sum(u * u, axis=1))[:, None]
    u[0] = u0
    w = np.gradient(u, t, axis=0, edge_order=2)

    m = np.empty(n)
    phase_of = np.empty(n, dtype=object)
    for p in plans:
        sel = t >= p.t_start - 1e-9 if p is not plans[0] else np.ones(n, bool)
        m[sel] = p.m_start - p.mdot * (t[sel] - p.t_start)
        phase_of[sel] = p.name
    return {"time": t, "r": r, "v": v, "m": m, "u": u, "w": w, "phase": phase_of}


def _phase_series(ts, name, plan):
    """time and variable arrays of one phase from a concatenated timeseries (duplicates removed)."""
    sel = np.asarray(ts["phase"]) == name
    t = np.asarray(ts["time"])[sel]
    out = {"time": t}
    for key in ("r", "v", "m", "u", "w"):
        out[key] = np.asarray(ts[key])[sel]
    # drop repeated times (segment boundaries) so interpolation is well defined
    keep = np.concatenate([[True], np.diff(t) > 1e-9 * max(1.0, abs(t[-1]))]) if t.size else sel[:0]
    return {k: v[keep] for k, v in out.items()}


def set_initial_guess(prob, mission, guess=None):
    """Write an initial guess into a set-up problem built by `build_problem`.

    guess: None (automatic guess), a `Solution` (warm start, e.g. from a coarser grid or a previous run)
    or a timeseries dict with keys time, phase, r, v, m, u, w as in `Solution.timeseries`.
    Fixed initial conditions (launch state, gross mass) and fixed durations always come from the mission.
    """
    meta = getattr(prob, "_mdo_ascent", None)
    plans = meta["plans"] if meta else plan_phases(mission)
    r0, v0, u0 = launch_state(mission)
    if guess is None:
        ts = automatic_guess(mission, plans)
        per_phase = None
    else:
        ts = guess.timeseries if isinstance(guess, Solution) else guess
        per_phase = True
    t_all = np.asarray(ts["time"])

    for k, plan in enumerate(plans):
        phase = _phase(prob, plan.pid)
        if per_phase and np.any(np.asarray(ts["phase"]) == plan.name):
            s = _phase_series(ts, plan.name, plan)
            t0, dur = float(s["time"][0]), float(s["time"][-1] - s["time"][0])
        else:
            t0 = plan.t_start
            dur = plan.duration
            s = None
        if plan.t_fixed:
            t0 = plan.t_start
        if plan.fixed:
            dur = plan.duration
        dur = float(np.clip(dur, plan.dur_min, plan.dur_max))
        phase.set_time_val(initial=t0, duration=dur)
        if s is None:
            sel = (t_all >= t0 - 1e-9) & (t_all <= t0 + dur + 1e-9)
            s = {key: np.asarray(ts[key])[sel] for key in ("time", "r", "v", "m", "u", "w")}
            if s["time"].size < 2:
                s = {key: np.asarray(ts[key])[[0, -1]] for key in ("time", "r", "v", "m", "u", "w")}
        # rescale the phase's own time axis onto [t0, t0 + dur]
        ts_ph = s["time"]
        span = ts_ph[-1] - ts_ph[0]
        tt = t0 + (ts_ph - ts_ph[0]) * (dur / span if span > 0 else 1.0)
        vals = {key: s[key].copy() for key in ("r", "v", "m", "u", "w")}
        if k == 0:
            vals["r"][0], vals["v"][0], vals["u"][0] = r0, v0, u0
            vals["m"][0] = mission.vehicle.gross_mass
        for key in ("r", "v", "m", "u"):
            phase.set_state_val(key, vals[key], time_vals=tt)
        phase.set_control_val("w", vals["w"], time_vals=tt)
    if meta is not None:
        meta["guess"] = "automatic" if guess is None else "warm"
    drv = prob.driver
    if guess is not None and hasattr(drv, "ipopt_iterations") and "mu_init" not in mission.optimizer.options:
        # near the optimum already: a small initial barrier keeps IPOPT there (Delta III 5 segments, same
        # grid: 79 iterations instead of 249 with the default mu_init = 0.1)
        drv.opt_settings["mu_init"] = WARM_MU_INIT


# ----------------------------------------------------------------------------------------------------------
# results
def _get(prob, pid, var, units=None):
    return prob.get_val(f"{TRAJ}.{pid}.timeseries.{var}", units=units)


def terminal_summary(mission, r, v):
    """The terminal dict of a Solution from the final state."""
    el = elements_from_rv(np.asarray(r, float), np.asarray(v, float), mu=mission.planet.mu)
    return {"altitude_km": (el["r_mag"] - mission.planet.radius) / 1e3, "a_km": el["a"] / 1e3,
            "e": float(el["e"]), "i_deg": math.degrees(el["i"]), "raan_deg": math.degrees(el["raan"]),
            "argp_deg": math.degrees(el["argp"]), "ta_deg": math.degrees(el["ta"]),
            "r_km": el["r_mag"] / 1e3, "v_m_s": float(el["v_mag"]), "fpa_deg": math.degrees(el["fpa"])}


def extract_solution(prob, mission, *, converged=None, nlp_iterations=None, wall_time=0.0, message=""):
    """A `Solution` from a problem that has been run (fields per solution.Solution)."""
    plans = prob._mdo_ascent["plans"] if hasattr(prob, "_mdo_ascent") else plan_phases(mission)
    drv = prob.driver
    if converged is None:
        converged = not bool(getattr(drv, "fail", False)) if hasattr(drv, "fail") else bool(drv.result.success)
    if nlp_iterations is None:
        nlp_iterations = int(getattr(drv, "ipopt_iterations", 0) or getattr(drv.result, "iter_count", 0))
    if not message:
        message = getattr(drv, "ipopt_message", "") or str(getattr(drv.result, "exit_status", ""))

    stab = prob._mdo_ascent.get("stability", []) if hasattr(prob, "_mdo_ascent") else []
    stab_report = []
    series = {}
    phases = []
    for plan in plans:
        t = _get(prob, plan.pid, "time", "s").ravel()
        block = {"time": t, "phase": np.array([plan.name] * t.size, dtype=object)}
        for var, units in (("r", "m"), ("v", "m/s"), ("m", "kg"), ("u", None), ("w", "1/s")):
            block[var] = _get(prob, plan.pid, var, units)
        for out in TIMESERIES_OUTPUTS:
            block[out] = _get(prob, plan.pid, out)
        # stability criterion (seed eq. 4): W (the largest of the phase's criteria), NaN without one
        block["W"] = np.full(t.size, np.nan)
        mine = [(sname, s) for sname, ph, s in stab if ph == plan.name]
        for out in STABILITY_TIMESERIES_OUTPUTS:
            block[out] = _get(prob, plan.pid, out).ravel() if mine else np.full(t.size, np.nan)
        for sname, s in mine:
            W = np.asarray(prob.get_val(f"{sname}.W")).ravel()
            block["W"] = np.fmax(block["W"], W)
            k = int(np.argmax(W))
            stab_report.append({"phase": plan.name, "system": sname, "tau_s": float(s.tau),
                                "w_max": float(s.w_max), "max_W": float(W[k]), "t_max_W": float(t[k]),
                                "active": bool(W[k] >= float(s.w_max) * (1.0 - 1e-3))})
        for key in list(block):
            if block[key].ndim == 2 and block[key].shape[1] == 1:
                block[key] = block[key][:, 0]
        for key, val in block.items():
            series.setdefault(key, []).append(val)
        phases.append(PhaseSummary(plan.name, float(t[0]), float(t[-1]), float(block["m"][0]),
                                   float(block["m"][-1])))
    timeseries = {k: np.concatenate(v) for k, v in series.items()}
    timeseries.update(flight_quantities(timeseries, mission.planet, mission.launch))
    r_f, v_f = timeseries["r"][-1], timeseries["v"][-1]
    sol = Solution(mission=mission.name, converged=bool(converged), final_mass=float(timeseries["m"][-1]),
                   final_time=float(timeseries["time"][-1]), nlp_iterations=int(nlp_iterations),
                   wall_time=float(wall_time), message=message, phases=phases,
                   terminal=terminal_summary(mission, r_f, v_f), timeseries=timeseries)
    if stab_report:
        sol.extra["stability"] = stab_report
        sol.extra["max_W"] = {}
        for rep in stab_report:
            sol.extra["max_W"][rep["phase"]] = max(rep["max_W"], sol.extra["max_W"].get(rep["phase"], -np.inf))
    sol.extra["events"] = flight_events(mission, timeseries, phases)
    sol.extra["constraints"] = constraint_table(mission, timeseries, sol.terminal,
                                                pids={p.name: p.pid for p in plans}, stability=stab_report,
                                                multipliers=driver_multipliers(drv))
    if not converged:
        sol.infeasibility = infeasibility_report(prob, mission, sol)
    return sol


#: Driver-scaled violation above which `infeasibility_report` counts a constraint as violated.
VERDICT_VIOLATION = 1e-4


def _is_terminal(name):
    """Whether a constraint is a final boundary constraint of a phase (Dymos ``var[final]``: the orbit
    elements, a burnout alpha), not a defect, linkage, path or initial condition."""
    return "[final]" in name


def infeasibility_report(prob, mission, sol=None):
    """Why the NLP did not converge: worst constraint violation and a verdict.

    'insufficient performance' when only terminal constraints (the orbit) are still violated (driver-scaled,
    > `VERDICT_VIOLATION`) with every free burn at its propellant-depletion bound, or when even an ideal
    (Tsiolkovsky) burn of all the propellant cannot reach the orbital speed; 'not converged' otherwise
    (e.g. a run stopped by max_iter with defects or path constraints still violated: a max-burnout-mass
    optimum also burns to depletion).
    """
    drv = prob.driver
    details = []
    worst, worst_scaled, worst_raw = "", 0.0, 0.0
    try:
        viol = drv.get_constraint_values(driver_scaling=False, viol=True)
        meta = drv._cons
        for name, val in viol.items():
            val = np.atleast_1d(np.asarray(val, float))
            if val.size == 0:
                continue
            raw = float(np.max(np.abs(val)))
            scaler = meta[name].get("total_scaler")
            s = np.atleast_1d(scaler if scaler is not None else 1.0)
            scaled = float(np.max(np.abs(val * (s if s.size in (1, val.size) else s[0]))))
            if raw > 0.0:
                details.append({"constraint": name, "max_violation": raw, "scaled": scaled})
            if scaled > worst_scaled:
                worst, worst_scaled, worst_raw = name, scaled, raw
    except Exception as err:  # pragma: no cover - report, never raise
        details.append({"error": f"constraint values unavailable: {err}"})
    details.sort(key=lambda d: -d.get("scaled", 0.0))

    plans = prob._mdo_ascent["plans"] if hasattr(prob, "_mdo_ascent") else plan_phases(mission)
    at_depletion = []
    for plan in plans:
        if plan.kind == "burn" and not plan.fixed:
            dur = float(_phase(prob, plan.pid).get_val("t_duration", units="s")[0])
            at_depletion.append(dur >= plan.dur_max * (1.0 - 1e-3))
    dv_ideal, dv_needed = ideal_delta_v(mission)
    violated = [d for d in details if d.get("scaled", 0.0) > VERDICT_VIOLATION]
    only_terminal = bool(violated) and all(_is_terminal(d.get("constraint", "")) for d in violated)
    # every burn at depletion is also where a converging max-burnout-mass run goes: without the dynamics and
    # path constraints met, an unfinished run (max_iter) is "not converged", never "insufficient performance"
    insufficient = (dv_ideal < dv_needed) or (only_terminal and bool(at_depletion) and all(at_depletion))
    return {"verdict": "insufficient performance" if insufficient else "not converged",
            "max_violation": worst_raw, "max_violation_scaled": worst_scaled, "worst_constraint": worst,
            "burns_at_propellant_depletion": bool(at_depletion and all(at_depletion)),
            "ideal_delta_v_m_s": dv_ideal, "orbit_speed_m_s": dv_needed, "details": details[:20]}


def ideal_delta_v(mission):
    """(Tsiolkovsky delta-v of the whole vehicle, inertial speed at the target minus the site's rotation).

    A necessary condition only: gravity and drag losses are ignored.
    """
    plans = plan_phases(mission)
    dv = 0.0
    for p in plans:
        if p.engine is None or p.mdot == 0.0:
            continue
        m0 = p.m_start
        m1 = p.m_start - p.mdot * p.dur_max
        isp = p.engine.isp_vac
        dv += C.G0 * isp * math.log(m0 / max(m1, 1e-9))
    _, speed = target_radius_speed(mission)
    _, v0, _ = launch_state(mission)
    return dv, speed - float(np.sqrt(v0 @ v0))


# ----------------------------------------------------------------------------------------------------------
# explicit integration of the optimal controls
class _ODEEval:
    """The AscentODE of one phase at a single node, as a plain function rhs(t, y)."""

    def __init__(self, mission, plan, aero_factory, wind, name):
        p = new_problem(name)
        kw = ode_kwargs(mission, plan, aero_factory=aero_factory, wind=wind, stability_rates=False)
        kw.pop("orbit")
        p.model.add_subsystem("ode", AscentODE(num_nodes=1, loads=False, **kw), promotes=["*"])
        p.setup(check=False)
        p.final_setup()
        self.p = p

    def __call__(self, y, w):
        p = self.p
        p.set_val("r", y[0:3][None, :], units="m")
        p.set_val("v", y[3:6][None, :], units="m/s")
        p.set_val("m", y[6:7], units="kg")
        p.set_val("u", y[7:10][None, :])
        p.set_val("w", w[None, :], units="1/s")
        p.model.run_solve_nonlinear()
        return np.concatenate([p.get_val("r_dot")[0], p.get_val("v_dot")[0], p.get_val("m_dot"),
                               p.get_val("u_dot")[0]])


def _segment_polynomials(t, x):
    """Per segment (t0, t1, interpolant): the Lagrange polynomial through the segment's nodes, i.e. the
    control of the collocation itself (a spline across segments would not be: w is continuous at segment
    boundaries but its rate is not, and the spline's integral then differs from the collocation's
    quadrature; seed case, 10 segments: 2 km and 36 m/s at stage-1 burnout instead of 1.2 m and 0.03 m/s)."""
    from scipy.interpolate import BarycentricInterpolator
    out = []
    for a, b in segment_bounds(t):
        ts, xs = np.asarray(t[a:b], float), np.asarray(x[a:b], float)
        if b - a == 1 or ts[-1] - ts[0] <= 0.0:
            continue
        out.append((ts[0], ts[-1], BarycentricInterpolator(ts, xs, axis=0)))
    return out


def simulate_solution(mission, sol, *, aero_factory=None, wind=None, rtol=1e-9, atol=None):
    """Integrate the optimal controls explicitly (SciPy DOP853) from the launch state through every phase,
    applying the mass drops between phases; compare with the collocated trajectory.

    The control w is interpolated per transcription segment by the Lagrange polynomial through the
    segment's nodes (`_segment_polynomials`) and each segment is integrated on its own, so the only
    difference from the collocation is its discretisation error.

    Returns a dict: position_m, velocity_m_s, mass_kg (terminal errors), per-phase errors, integrated
    terminal elements, the number of right-hand-side evaluations and the verdict (`grid_verdict`).
    """
    from scipy.integrate import solve_ivp

    plans = plan_phases(mission)
    wind = wind_profile(mission) if wind is None else wind
    ts = sol.timeseries
    r0, v0, _ = launch_state(mission)
    y = np.concatenate([r0, v0, [mission.vehicle.gross_mass], np.asarray(ts["u"])[0]])
    per_phase = []
    nfev = 0
    if atol is None:
        atol = np.array([1e-3] * 3 + [1e-6] * 3 + [1e-6] + [1e-10] * 3)
    for k, plan in enumerate(plans):
        sel = np.asarray(ts["phase"]) == plan.name
        t_all = np.asarray(ts["time"])[sel]
        if k > 0:
            y = y.copy()
            y[6] -= sol.phases[k - 1].m_end - sol.phases[k].m_start   # the drop of the solution
        f = _ODEEval(mission, plan, aero_factory, wind, name=f"sim_{plan.pid}_{k}")
        for t0, t1, w_of_t in _segment_polynomials(t_all, np.asarray(ts["w"])[sel]):
            res = solve_ivp(lambda tt, yy, f=f, w_of_t=w_of_t: f(yy, np.asarray(w_of_t(tt))), (t0, t1), y,
                            method="DOP853", rtol=rtol, atol=atol)
            nfev += res.nfev
            y = res.y[:, -1]
        ref = np.concatenate([np.asarray(ts[key])[sel][-1].ravel() for key in ("r", "v", "m", "u")])
        err = y - ref
        per_phase.append({"phase": plan.name, "position_m": float(np.sqrt(err[0:3] @ err[0:3])),
                          "velocity_m_s": float(np.sqrt(err[3:6] @ err[3:6])), "mass_kg": float(abs(err[6]))})
    last = per_phase[-1]
    out = {"position_m": last["position_m"], "velocity_m_s": last["velocity_m_s"], "mass_kg": last["mass_kg"],
           "terminal": terminal_summary(mission, y[0:3], y[3:6]), "phases": per_phase, "nfev": int(nfev),
           "method": "scipy DOP853 per transcription segment (control: the segment's Lagrange polynomial), "
                     "chained through the phases from the launch state"}
    out.update(grid_verdict(mission, out))
    return out


#: Relative terminal error of the explicit simulation below which the grid is called adequate: the position
#: error over the target radius and the velocity error over the orbital speed (1e-4: 656 m and 0.78 m/s
#: for a 185 km circular orbit).
SIMULATION_REL_TOL = 1e-4


def grid_verdict(mission, sim, rel_tol=SIMULATION_REL_TOL):
    """{'adequate': bool, 'threshold_position_m', 'threshold_velocity_m_s', 'rel_tol'}: whether the explicit
    simulation's terminal errors are below rel_tol times the target radius and speed."""
    rad, speed = target_radius_speed(mission)
    tol_r, tol_v = rel_tol * rad, rel_tol * speed
    ok = bool(sim["position_m"] <= tol_r and sim["velocity_m_s"] <= tol_v)
    return {"adequate": ok, "threshold_position_m": tol_r, "threshold_velocity_m_s": tol_v, "rel_tol": rel_tol}


# ----------------------------------------------------------------------------------------------------------
# solve
def run_problem(prob):
    """run_driver, returning (converged, iterations, message, seconds); never raises on a failed solve."""
    t0 = _time.perf_counter()
    try:
        failed = prob.run_driver()
        drv = prob.driver
        failed = bool(getattr(drv, "fail", failed if isinstance(failed, bool) else not drv.result.success))
        msg = getattr(drv, "ipopt_message", "") or str(getattr(drv.result, "exit_status", ""))
        iters = int(getattr(drv, "ipopt_iterations", 0) or getattr(drv.result, "iter_count", 0) or 0)
    except Exception as err:  # a model evaluation failure must end in a report, not a traceback
        failed, msg, iters = True, f"{type(err).__name__}: {err}", 0
        try:
            prob.run_model()
        except Exception:
            pass
    return (not failed), iters, msg, _time.perf_counter() - t0


def objective_value(prob, scaled):
    """{'objective_value', 'objective_units', 'objective_name'}: a driver-scaled objective value (as IPOPT
    reports it) in the mission's units: the final mass in kg (scaled = m_f / ref, `scales`)."""
    meta = getattr(prob, "_mdo_ascent", None)
    if meta is None or scaled is None or not meta.get("objective_ref"):
        return {}
    return {"objective_value": float(scaled) * meta["objective_ref"], "objective_units": "kg",
            "objective_name": "final mass"}


def solve(mission, *, progress=None, guess=None, aero_factory=None, simulate=True, grids=None, name=None,
          wind=None, keep_problem=False, iteration_progress=None):
    """Solve `mission`: build, guess, optimise on each grid of the mesh sequence, simulate, extract.

    grids: list of segments per phase (default ``[mission.grid.num_segments] + mission.grid.refine``); each
    grid after the first is warm started from the solution on the previous one. guess: optional warm start
    (a `Solution` or its timeseries) for the first grid. progress: optional callable(str). wind: a
    `WindProfile` in place of the mission's table (physics.wind on). iteration_progress: optional
    callable(dict) the IPOPT driver calls every 10 iterations (keys iteration, objective, infeasibility,
    dual_infeasibility, mu, stage, and the objective in kg: objective_value, objective_units, objective_name,
    `objective_value`). keep_problem: park the last grid's (cleaned-up) om.Problem in
    ``solution.extra["problem"]`` (the CLI draws n2.html from it instead of building one more).

    ``simulate_terminal_error`` holds the explicit simulation's terminal errors and the plain verdict
    ``adequate`` (position and velocity errors below ``rel_tol`` times the target radius and speed, the
    thresholds given): whether the grid resolves the trajectory.
    """
    say = progress or (lambda msg: None)
    grids = list(grids) if grids is not None else [mission.grid.num_segments] + list(mission.grid.refine)
    t_start = _time.perf_counter()
    dv_ideal, dv_needed = ideal_delta_v(mission)
    if dv_ideal < dv_needed:
        # not even an ideal burn of all the propellant reaches the orbital speed: no NLP to solve
        say(f"ideal delta-v {dv_ideal:.0f} m/s < {dv_needed:.0f} m/s needed: insufficient performance")
        prob = build_problem(mission, num_segments=grids[0], setup=True,
                             name=f"{name}_{grids[0]}" if name else None, aero_factory=aero_factory, wind=wind)
        prob.run_model()
        msg = (f"insufficient performance: ideal delta-v {dv_ideal:.1f} m/s is below the {dv_needed:.1f} m/s "
               f"needed (orbital speed minus the launch site's rotation); not optimised")
        sol = extract_solution(prob, mission, converged=False, nlp_iterations=0,
                               wall_time=_time.perf_counter() - t_start, message=msg)
        sol.infeasibility["where"] = "initial guess (no optimisation)"
        prob.cleanup()
        return sol
    history = []
    sol = None
    prev = guess
    total_iter = 0
    for j, nseg in enumerate(grids):
        pname = f"{name}_{nseg}" if name else None
        t_build = _time.perf_counter()
        prob = build_problem(mission, num_segments=nseg, setup=True, name=pname, aero_factory=aero_factory,
                             wind=wind)
        if prev is not None:
            set_initial_guess(prob, mission, prev)
        t_build = _time.perf_counter() - t_build
        say(f"grid {j + 1}/{len(grids)}: {nseg} segments per phase, {'warm' if prev is not None else 'automatic'}"
            f" guess")
        if iteration_progress is not None and "progress" in getattr(prob.driver, "options", {}):
            prob.driver.options["progress"] = lambda info, nseg=nseg, prob=prob: iteration_progress(
                {**info, **objective_value(prob, info.get("objective")), "stage": f"{nseg} seg"})
        ok, iters, msg, secs = run_problem(prob)
        total_iter += iters
        sol = extract_solution(prob, mission, converged=ok, nlp_iterations=iters, wall_time=secs, message=msg)
        timings = dict(getattr(prob.driver, "timings", None) or {})
        history.append({"num_segments": nseg, "iterations": iters, "seconds": secs, "converged": ok,
                        "final_mass": sol.final_mass, "message": msg, "build_seconds": t_build,
                        # driver: 'coloring' (sparsity + coloring), 'solve' (IPOPT incl. model and totals),
                        # 'model', 'totals'
                        "driver_timings": {k: float(v) for k, v in timings.items()}})
        say(f"grid {nseg}: {'converged' if ok else 'NOT converged'} in {iters} iterations, {secs:.1f} s, "
            f"final mass {sol.final_mass:.3f} kg ({msg})")
        prob.cleanup()
        if keep_problem and (j == len(grids) - 1 or not ok):
            sol.extra["problem"] = prob         # for n2.html; results.py does not serialise it
        if not ok:
            break
        prev = sol
    sol.nlp_iterations = total_iter
    sol.extra["grid_history"] = history
    sol.extra["problem_name"] = prob._name if hasattr(prob, "_name") else None
    if simulate and sol.converged:
        attach_simulation(mission, sol, aero_factory=aero_factory, wind=wind, say=say)
        from .dropped import attach_dropped_stages
        say("propagating the dropped stages to the ground")
        attach_dropped_stages(mission, sol, aero_factory=aero_factory, wind=wind)
    sol.wall_time = _time.perf_counter() - t_start
    return sol


def attach_simulation(mission, sol, *, aero_factory=None, wind=None, say=None):
    """Simulate `sol`'s controls (`simulate_solution`) and fill ``sol.simulate_terminal_error`` (terminal
    errors, verdict ``adequate`` and its thresholds) and ``sol.extra['simulation']``; a failure is reported
    there (key ``error``), never raised."""
    try:
        (say or (lambda msg: None))("simulating the optimal controls")
        t_sim = _time.perf_counter()
        sim = simulate_solution(mission, sol, aero_factory=aero_factory, wind=wind)
        sim["seconds"] = _time.perf_counter() - t_sim
        sol.simulate_terminal_error = {k: sim[k] for k in ("position_m", "velocity_m_s", "mass_kg", "adequate",
                                                           "threshold_position_m", "threshold_velocity_m_s",
                                                           "rel_tol")}
        sol.extra["simulation"] = sim
    except Exception as err:  # pragma: no cover - a report, not a traceback
        sol.simulate_terminal_error = {"error": f"{type(err).__name__}: {err}"}
    return sol
