"""Dropped stages (ballistic flight with drag to the ground) against a separate integration written out
here, and the events list."""
import dataclasses
import math
from pathlib import Path

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from mdo_ascent import dropped, flight, load_mission
from mdo_ascent import trajectory as T

from .test_results import synthetic_solution

PROBLEMS = Path(__file__).resolve().parents[1] / "problems"


def _constant_drag_seed():
    """The seed mission with spherical gravity, the exponential atmosphere and constant C_D (no wind)."""
    m = load_mission(PROBLEMS / "seed_two_stage.toml")
    phys = dataclasses.replace(m.physics, gravity="spherical", atmosphere="exponential", wind=False, aero="constant")
    return dataclasses.replace(m, physics=phys)


def _separate_integration(m, t0, r0, v0, mass):
    """r'' = -mu r / |r|^3 - q S C_D / mass * (v - omega x r) / |v - omega x r|, rho = rho0 exp(-h / H)."""
    mu, rad, om = m.planet.mu, m.planet.radius, np.array([0.0, 0.0, m.planet.omega])
    rho0, hs = m.atmosphere.rho0, m.atmosphere.scale_height
    area, cd = m.vehicle.reference_area, m.vehicle.cd

    def rhs(t, y):
        r, v = y[:3], y[3:]
        rn = math.sqrt(r @ r)
        air = v - np.cross(om, r)
        sp = math.sqrt(air @ air)
        rho = rho0 * math.exp(-(rn - rad) / hs)
        return np.concatenate([v, -mu * r / rn ** 3 - 0.5 * rho * sp * cd * area / mass * air])

    def hit(t, y):
        return math.sqrt(y[:3] @ y[:3]) - rad
    hit.terminal, hit.direction = True, -1
    res = solve_ivp(rhs, (t0, t0 + 3600.0), np.concatenate([r0, v0]), method="LSODA", rtol=1e-10, atol=1e-6,
                    events=hit)
    return float(res.t_events[0][0]), res.y_events[0][0]


def test_impact_point_against_a_separate_integration():
    m = _constant_drag_seed()
    _, _, up = T.launch_state(m)
    # a stage leaving at 60 km with 2.5 km/s at 20 deg above the horizontal, due north-east
    _, east, north = flight.local_frame(up[None, :])
    horiz = (east[0] + north[0]) / math.sqrt(2.0)
    r0 = up * (m.planet.radius + 60e3)
    v_rel = 2500.0 * (math.cos(math.radians(20.0)) * horiz + math.sin(math.radians(20.0)) * up)
    v0 = v_rel + np.cross([0.0, 0.0, m.planet.omega], r0)
    t0, mass = 150.0, 14000.0
    plan = T.plan_phases(m)[1]
    res = dropped.propagate(m, plan, t0, r0, v0, mass, name="t_dropped_check")
    assert res.status == 1
    t_ref, y_ref = _separate_integration(m, t0, r0, v0, mass)
    assert float(res.t_events[0][0]) == pytest.approx(t_ref, rel=1e-6)
    assert np.sqrt(np.sum((res.y_events[0][0][:3] - y_ref[:3]) ** 2)) < 50.0          # m, after ~900 km


def test_dropped_stage_records_and_events():
    """The separations of a fabricated solution of the seed mission: the mass dropped is the solution's."""
    m = _constant_drag_seed()
    sol = synthetic_solution()
    # the synthetic solution names its phases stage1 / stage2; give the mission the same two phases
    stage1, _, stage2 = m.phases
    m = dataclasses.replace(m, phases=[stage1, dataclasses.replace(stage2, drop=["stage1"])])
    seps = dropped.separations(m, sol)
    assert [(s[0], s[1]) for s in seps] == [("stage1", 1)]
    assert seps[0][3] == pytest.approx(sol.phases[0].m_end - sol.phases[1].m_start)
    ev = flight.events(m, sol.timeseries, sol.phases)
    names = [e["name"] for e in ev]
    assert names[0] == "lift-off" and names[-1] == "insertion" and "separation: stage1" in names
    sep = ev[names.index("separation: stage1")]
    assert sep["t_s"] == pytest.approx(100.0) and sep["mass_kg"] == pytest.approx(sol.phases[0].m_end)
    ins = ev[-1]
    v = sol.timeseries["v"][-1]
    assert ins["speed_m_s"] == pytest.approx(math.sqrt(v @ v)) and ins["mass_kg"] == pytest.approx(sol.final_mass)
    assert ins["altitude_km"] == pytest.approx(200.0)


@pytest.mark.parametrize("workers", [2, 1], ids=["forked", "serial"])
def test_dropped_stages_beside_the_simulation_are_the_serial_records(monkeypatch, workers):
    """attach_simulation_and_dropped_stages (the dropped stages propagated in a forked child while the
    simulation runs, or in turn on one core) writes the records attach_dropped_stages writes."""
    from mdo_ascent import forked
    m = _constant_drag_seed()
    sol = synthetic_solution()
    stage1, _, stage2 = m.phases
    m = dataclasses.replace(m, phases=[stage1, dataclasses.replace(stage2, drop=["stage1"])])
    ref = dropped.dropped_stages(m, sol)
    assert ref[0]["impact_lat_deg"] is not None             # the case has an impact to compare
    monkeypatch.setattr(forked, "default_workers", lambda: workers)
    from mdo_ascent.trajectory import dropped as TD
    real, started = TD._start_dropped_stages, []

    def spy(*args):
        job = real(*args)
        started.append(job is not None)
        return job
    monkeypatch.setattr(TD, "_start_dropped_stages", spy)
    said = []
    out = T.attach_simulation_and_dropped_stages(m, sol, say=said.append)
    assert started == [workers > 1 and forked.fork_safe()]
    assert out.extra["dropped_stages"] == ref
    assert "simulation" in out.extra or "error" in out.simulate_terminal_error
    assert "propagating the dropped stages to the ground" in said


def test_the_bodies_share_one_coast_ode(monkeypatch):
    """`dropped._coast_ode`: the bodies dropped at the start of different phases fly the same engine-less ODE
    (`plan.ode_kwargs`), so they share one one-node problem; other ODE options (another wind) get their own. A body
    propagated with the shared evaluator, after another body, has the trajectory it has with its own."""
    from mdo_ascent.trajectory import dropped as TD
    m = _constant_drag_seed()
    plans = T.plan_phases(m)
    built = []
    real = TD._ODEEval

    def counting(*args, **kwargs):
        built.append(kwargs.get("name"))
        return real(*args, **kwargs)
    monkeypatch.setattr(TD, "_ODEEval", counting)
    shared = []
    f1 = TD._coast_ode(m, plans[1], None, None, "t_coast_a", shared)
    f2 = TD._coast_ode(m, plans[2], None, None, "t_coast_b", shared)
    assert f1 is f2 and built == ["t_coast_a"]
    other_wind = T.wind_profile(dataclasses.replace(m, physics=dataclasses.replace(m.physics, wind=True)))
    assert TD._coast_ode(m, plans[2], None, other_wind, "t_coast_c", shared) is not f1 and len(shared) == 2
    _, _, up = T.launch_state(m)
    r0 = up * (m.planet.radius + 60e3)
    v0 = 2000.0 * up + np.cross([0.0, 0.0, m.planet.omega], r0) + 1500.0 * np.cross([0.0, 0.0, 1.0], up)
    first = dropped.propagate(m, plans[1], 100.0, r0, v0, 9000.0, name="t_coast_d", evaluators=shared)
    after = dropped.propagate(m, plans[2], 150.0, r0 * 1.001, v0 * 0.99, 4000.0, name="t_coast_e",
                              evaluators=shared)
    alone = dropped.propagate(m, plans[2], 150.0, r0 * 1.001, v0 * 0.99, 4000.0, name="t_coast_f")
    assert first.status == 1 and after.status == 1
    assert np.array_equal(after.t, alone.t) and np.array_equal(after.y, alone.y)
    assert built == ["t_coast_a", "t_coast_c", "t_coast_f"]
