"""The ECI formulation (``[model] states = "eci"``): `ReentryODE`, states r, v, and the glide flown with given
controls (`simulate_controls`, the `simulated_guess` of this formulation)."""
from __future__ import annotations

import time as _time

import numpy as np
import openmdao.api as om

from ..components.airflow import RelativeAirflowComp
from ..components.entry import BankLiftComp, GlideEOMComp, RangeComp
from ..components.geometry import AltitudeComp
from ..components.gravity import GravityComp
from ..components.wind import WindComp
from ..trajectory.problem import new_problem
from .geometry import _heading_vector, entry_state
from .models import _add_aero, _add_heating_and_loads, _atmosphere_comp, _declare_ode_options

#: ODE outputs added to the timeseries (states r, v and controls alpha, bank come by themselves).
TIMESERIES_OUTPUTS = ("h", "airspeed", "fpa_rel", "q", "mach", "rho", "CL", "CD", "heat_flux", "load_factor",
                      "crossrange", "downrange", "lat", "lon", "v_rel")

class ReentryODE(om.Group):
    """Unpowered 3-DOF entry dynamics in ECI with alpha and bank as inputs (see the module docstring).

    Promoted inputs: r, v, m, alpha, bank, time. Outputs: h, rho, g, v_air, v_rel, airspeed, q, mach, d,
    l, fpa_rel, CL, CD, heat_flux (when a heating model is given), load_factor, downrange, crossrange, lat,
    lon, r_dot, v_dot (tagged state rates).
    """

    def initialize(self):
        _declare_ode_options(self.options)

    def setup(self):
        nn = self.options["num_nodes"]
        ms = self.options["mission"]
        pl, ph, veh = ms.planet, ms.physics, ms.vehicle
        if ph.gravity not in ("spherical", "j2"):
            raise ValueError(f"ReentryODE: physics.gravity must be 'spherical' or 'j2', got {ph.gravity!r}")
        self.add_subsystem("altitude", AltitudeComp(num_nodes=nn, radius=pl.radius),
                           promotes_inputs=["r"], promotes_outputs=["h"])
        self.add_subsystem("atmosphere", _atmosphere_comp(ms, nn), promotes_inputs=["h"],
                           promotes_outputs=["rho", "sos"])
        self.add_subsystem("gravity", GravityComp(num_nodes=nn, model=ph.gravity, mu=pl.mu, radius=pl.radius,
                                                  j2=pl.j2),
                           promotes_inputs=["r"], promotes_outputs=["g"])
        self.add_subsystem("air", WindComp(num_nodes=nn, profile=None, omega=pl.omega),
                           promotes_inputs=["r", "h"], promotes_outputs=["v_air"])
        # RelativeAirflowComp's u-dependent outputs (alpha, l) are not used: alpha is a control and the lift
        # direction comes from the bank angle. Its input u is left at its default (unconnected).
        self.add_subsystem("airflow", RelativeAirflowComp(num_nodes=nn),
                           promotes_inputs=["v", "v_air", "rho", "sos"],
                           promotes_outputs=["v_rel", "airspeed", "q", "mach", "d"])
        self.add_subsystem("lift", BankLiftComp(num_nodes=nn), promotes_inputs=["r", "v_rel", "bank"],
                           promotes_outputs=["l", "fpa_rel"])
        _add_aero(self, ms, nn, self.options["aero_factory"])
        _add_heating_and_loads(self, ms, nn, "airspeed")
        r0, v0 = entry_state(ms)
        self.add_subsystem("range", RangeComp(num_nodes=nn, r0=r0, heading0=_heading_vector(ms), omega=pl.omega),
                           promotes_inputs=["r", "time"],
                           promotes_outputs=["downrange", "crossrange", "lat", "lon"])
        self.add_subsystem("eom", GlideEOMComp(num_nodes=nn, reference_area=veh.reference_area),
                           promotes_inputs=["v", "m", "CD", "CL", "q", "d", "l", "g"],
                           promotes_outputs=["r_dot", "v_dot"])

class _ODEEval:
    """The ReentryODE at a single node as a plain function of (t, r, v, alpha, bank)."""

    def __init__(self, mission, name):
        p = new_problem(name)
        p.model.add_subsystem("ode", ReentryODE(num_nodes=1, mission=mission), promotes=["*"])
        p.setup(check=False)
        p.set_val("m", [mission.vehicle.mass], units="kg")
        p.final_setup()
        self.p = p

    def __call__(self, t, y, alpha, bank, outputs=("r_dot", "v_dot")):
        p = self.p
        p.set_val("r", y[0:3][None, :], units="m")
        p.set_val("v", y[3:6][None, :], units="m/s")
        p.set_val("alpha", [alpha], units="rad")
        p.set_val("bank", [bank], units="rad")
        p.set_val("time", [t], units="s")
        p.model.run_solve_nonlinear()
        return np.concatenate([np.ravel(p.get_val(o)) for o in outputs])


def simulate_controls(mission, t_ctrl, alpha, bank, *, t_end, stop_at_terminal=False, rtol=1e-8, atol=None,
                      n_out=201, name=None):
    """Integrate the ReentryODE from the entry state with the controls interpolated (piecewise linear) from
    (t_ctrl, alpha, bank); SciPy DOP853. With ``stop_at_terminal`` the integration stops when the terminal
    speed, or the terminal altitude, is reached. Returns a timeseries dict (time, r, v, alpha, bank, h,
    airspeed) on `n_out` points and the SciPy result."""
    from scipy.integrate import solve_ivp

    f = _ODEEval(mission, name or f"reentry_sim_{id(mission)}_{int(_time.time() * 1e6) % 10**7}")
    t_ctrl, alpha, bank = (np.asarray(x, float) for x in (t_ctrl, alpha, bank))

    def ctrl(t):
        return float(np.interp(t, t_ctrl, alpha)), float(np.interp(t, t_ctrl, bank))

    def rhs(t, y):
        return f(t, y, *ctrl(t))

    tm = mission.terminal
    events = []
    if stop_at_terminal:
        rad = mission.planet.radius
        h_stop = tm.altitude if tm.altitude is not None else 0.0

        def hit_ground(t, y):
            return np.sqrt(y[0:3] @ y[0:3]) - rad - h_stop
        hit_ground.terminal = True
        events.append(hit_ground)
        if tm.speed is not None:
            def slow(t, y):
                return f(t, y, *ctrl(t), outputs=("airspeed",))[0] - tm.speed
            slow.terminal = True
            events.append(slow)
    if atol is None:
        atol = np.array([1e-3] * 3 + [1e-6] * 3)
    r0, v0 = entry_state(mission)
    res = solve_ivp(rhs, (0.0, float(t_end)), np.concatenate([r0, v0]), method="DOP853", rtol=rtol, atol=atol,
                    events=events or None, dense_output=True)
    t = np.linspace(0.0, float(res.t[-1]), n_out)
    y = res.sol(t)
    a, b = np.array([ctrl(tt) for tt in t]).T
    return {"time": t, "r": y[0:3].T, "v": y[3:6].T, "alpha": a, "bank": b}, res
