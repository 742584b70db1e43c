"""Wind-shear stability criterion, seed eq. (4).

    W(t, tau) = S / (F sin(delta_max)) * (l_CP / l_G) * integral_{t - tau/2}^{t + tau/2} q |dC_L/dt| dt'

`StabilityComp` evaluates W at every node of one phase from that phase's node values of time, q, dC_L/dt
and thrust. The pulse integral is taken over the piecewise-linear interpolant of f = q |dC_L/dt| through
the nodes, held constant beyond the first and last node (a pulse straddling a phase end sees the end
value). With these choices the integral is continuously differentiable in the node times and the window
position, so a free phase duration is no problem. Where the node spacing is wider than tau the integral
tends to tau * f(t), the instantaneous criterion, which is the right limit.

|dC_L/dt| is smoothed as sqrt(x^2 + eps^2) (option ``eps``) so that W is differentiable where dC_L/dt
changes sign.

Nodes may repeat (Radau timeseries duplicate segment boundaries): zero-width intervals contribute nothing.
"""
import numpy as np
import openmdao.api as om


def pulse_integral(t, f, tau):
    """Integral of the piecewise-linear interpolant of f(t) over [t_k - tau/2, t_k + tau/2] for every node k.

    Beyond the end nodes f is held constant. `t` must be non-decreasing. Works with complex-step inputs.

    Returns
    -------
    I : (n,) array
    dI_df : (n, n) array, dI_k/df_j
    dI_dt : (n, n) array, dI_k/dt_j (window centre and interval ends both move with t)
    """
    t = np.asarray(t)
    f = np.asarray(f)
    n = t.size
    dtype = np.result_type(t, f, float)
    half = 0.5 * tau
    a = t - half                     # window starts, (n,)
    b = t + half                     # window ends
    I = np.zeros(n, dtype=dtype)
    dI_df = np.zeros((n, n), dtype=dtype)
    dI_dt = np.zeros((n, n), dtype=dtype)
    rows = np.arange(n)

    # --- held ends: f_0 on (-inf, t_0], f_{n-1} on [t_{n-1}, inf) ---
    left = np.real(b) > np.real(t[0])
    len_l = np.where(left, t[0], b) - a          # min(b, t0) - a, always >= tau-ish when window starts before t0
    on_l = np.real(a) < np.real(t[0])
    len_l = np.where(on_l, len_l, 0.0)
    I += f[0] * len_l
    dI_df[:, 0] += len_l
    # d(len_l): d(min(b,t0)) - d(a); a = t_k - half, b = t_k + half
    dI_dt[rows, rows] += np.where(on_l, np.where(left, 0.0, 1.0) - 1.0, 0.0) * f[0]
    dI_dt[:, 0] += np.where(on_l & left, 1.0, 0.0) * f[0]

    right = np.real(a) < np.real(t[-1])
    len_r = b - np.where(right, t[-1], a)        # b - max(a, t_{n-1})
    on_r = np.real(b) > np.real(t[-1])
    len_r = np.where(on_r, len_r, 0.0)
    I += f[-1] * len_r
    dI_df[:, -1] += len_r
    dI_dt[rows, rows] += np.where(on_r, 1.0 - np.where(right, 0.0, 1.0), 0.0) * f[-1]
    dI_dt[:, -1] -= np.where(on_r & right, 1.0, 0.0) * f[-1]

    if n < 2:
        return I, dI_df, dI_dt

    # --- interior intervals [t_j, t_{j+1}], broadcast over windows k (rows) and intervals j (cols) ---
    tj, tj1 = t[:-1][None, :], t[1:][None, :]
    fj, fj1 = f[:-1][None, :], f[1:][None, :]
    width = tj1 - tj
    nonzero = np.real(width) > 0.0
    safe_w = np.where(nonzero, width, 1.0)
    s = np.where(nonzero, (fj1 - fj) / safe_w, 0.0)          # slope of each interval
    A, B = a[:, None], b[:, None]
    lo_is_a = np.real(A) > np.real(tj)
    hi_is_b = np.real(B) < np.real(tj1)
    lo = np.where(lo_is_a, A, tj)
    hi = np.where(hi_is_b, B, tj1)
    active = nonzero & (np.real(hi) > np.real(lo))
    L = np.where(active, hi - lo, 0.0)
    mid = 0.5 * (lo + hi)
    val = fj + s * (mid - tj)
    I += np.sum(L * val, axis=1)

    # derivatives of one interval's contribution P = L * val
    # w.r.t. f_j and f_{j+1}: val depends on f_j (1 - (mid - tj)/w) and f_{j+1} ((mid - tj)/w)
    frac = np.where(nonzero, (mid - tj) / safe_w, 0.0)
    dP_dfj = L * (1.0 - frac)
    dP_dfj1 = L * frac
    dI_df[:, :-1] += dP_dfj
    dI_df[:, 1:] += dP_dfj1

    # w.r.t. times. P = (hi - lo) * (fj + s (mid - tj)), s = (fj1 - fj)/(tj1 - tj)
    dP_dlo = -val + L * s * 0.5
    dP_dhi = val + L * s * 0.5
    ds_dtj = np.where(nonzero, s / safe_w, 0.0)      # ds/dtj = (fj1 - fj)/w^2 = s/w
    ds_dtj1 = -ds_dtj
    dP_dtj_direct = L * (ds_dtj * (mid - tj) - s)    # through s and the explicit -tj
    dP_dtj1_direct = L * ds_dtj1 * (mid - tj)
    dP_dlo = np.where(active, dP_dlo, 0.0)
    dP_dhi = np.where(active, dP_dhi, 0.0)
    dP_dtj_direct = np.where(active, dP_dtj_direct, 0.0)
    dP_dtj1_direct = np.where(active, dP_dtj1_direct, 0.0)
    # lo is a_k (moves with t_k) or t_j; hi is b_k (moves with t_k) or t_{j+1}
    dI_dt[rows, rows] += np.sum(np.where(lo_is_a, dP_dlo, 0.0) + np.where(hi_is_b, dP_dhi, 0.0), axis=1)
    dtj = dP_dtj_direct + np.where(lo_is_a, 0.0, dP_dlo)
    dtj1 = dP_dtj1_direct + np.where(hi_is_b, 0.0, dP_dhi)
    dI_dt[:, :-1] += dtj
    dI_dt[:, 1:] += dtj1
    return I, dI_df, dI_dt


class StabilityComp(om.ExplicitComponent):
    """Seed eq. (4): the stability criterion W(t, tau) at every node of one phase.

    Inputs are the phase's node values (e.g. its timeseries) of time, dynamic pressure, dC_L/dt and
    thrust. W couples each node to the nodes within tau/2 of it, so its partials are dense within the phase.
    """

    def initialize(self):
        self.options.declare("num_nodes", types=int, desc="number of nodes of the phase")
        self.options.declare("tau", types=float, desc="pulse duration tau, s (seed eq. 4)")
        self.options.declare("reference_area", types=float, desc="aerodynamic reference area S, m**2")
        self.options.declare("delta_max", types=float, desc="maximum control deflection delta_max, rad")
        self.options.declare("lcp_over_lg", types=float, desc="moment-arm ratio l_CP / l_G, -")
        self.options.declare("eps", types=float, default=1e-6,
                             desc="smoothing of |dC_L/dt| as sqrt(x**2 + eps**2), 1/s")

    def _check_options(self):
        o = self.options
        for key in ("tau", "reference_area", "lcp_over_lg", "eps"):
            if not o[key] > 0.0:
                raise ValueError(f"StabilityComp option '{key}' must be > 0, got {o[key]!r}")
        if not 0.0 < o["delta_max"] <= 0.5 * np.pi:
            raise ValueError(f"StabilityComp option 'delta_max' must be in (0, pi/2] rad, got {o['delta_max']!r}")

    def setup(self):
        self._check_options()
        nn = self.options["num_nodes"]
        self.add_input("time", shape=(nn,), units="s", desc="time at the phase's nodes (non-decreasing)")
        self.add_input("q", shape=(nn,), units="Pa", desc="dynamic pressure at the nodes")
        self.add_input("CL_dot", shape=(nn,), units="1/s", desc="time derivative of the lift coefficient")
        self.add_input("thrust", shape=(nn,), units="N", desc="thrust at the nodes")
        self.add_output("W", shape=(nn,), units=None, desc="stability criterion W(t, tau), seed eq. 4")
        # W_k couples node k to every node that its pulse window can reach: dense within the phase.
        self.declare_partials("W", ["time", "q", "CL_dot"])
        ar = np.arange(nn)
        self.declare_partials("W", "thrust", rows=ar, cols=ar)

    def _prefactor(self):
        o = self.options
        return o["reference_area"] * o["lcp_over_lg"] / np.sin(o["delta_max"])

    def _parts(self, inputs):
        eps = self.options["eps"]
        cld = inputs["CL_dot"]
        absc = np.sqrt(cld * cld + eps * eps)
        f = inputs["q"] * absc
        I, dI_df, dI_dt = pulse_integral(inputs["time"], f, self.options["tau"])
        return absc, I, dI_df, dI_dt

    def compute(self, inputs, outputs):
        _, I, _, _ = self._parts(inputs)
        outputs["W"] = self._prefactor() * I / inputs["thrust"]

    def compute_partials(self, inputs, partials):
        absc, I, dI_df, dI_dt = self._parts(inputs)
        scale = self._prefactor() / inputs["thrust"]          # (nn,), per row
        partials["W", "time"] = scale[:, None] * dI_dt
        partials["W", "q"] = scale[:, None] * dI_df * absc[None, :]
        partials["W", "CL_dot"] = scale[:, None] * dI_df * (inputs["q"] * inputs["CL_dot"] / absc)[None, :]
        partials["W", "thrust"] = -scale * I / inputs["thrust"]


def _outer_rows(a, B):
    """Row vector a^T (n,3) times matrix B (n,3,3) -> (n,3)."""
    return np.einsum("ni,nij->nj", a, B)


def _proj(x):
    """I - x x^T for each row of x: (n,3,3)."""
    return np.eye(3)[None, :, :] - x[:, :, None] * x[:, None, :]


def lift_rate(v_rel, v_rel_dot, u, w, sos, sos_dot, CL_mach, CL_alpha, eps_v, eps_a, partials=False):
    """Time derivatives of Mach, alpha and C_L along the trajectory, by the chain rule.

    d = V/|V|_eps (|V|_eps = sqrt(V.V + eps_v^2)), u_hat = u/|u|, cos(alpha) = -u_hat.d, and
      alpha_dot = (u_hat_dot . d + u_hat . d_dot) / sin(alpha), sin(alpha) ~ sqrt(|u_perp|^2 + eps_a^2),
      M_dot = A_dot / a - A a_dot / a^2,   C_L_dot = dC_L/dM M_dot + dC_L/dalpha alpha_dot.
    With `partials`, also returns a dict of the Jacobians of (mach_dot, alpha_dot, CL_dot).
    """
    V, Vd = v_rel, v_rel_dot
    A = np.sqrt(np.sum(V * V, axis=1) + eps_v**2)
    d = V / A[:, None]
    Ad = np.sum(d * Vd, axis=1)
    dd = (Vd - d * Ad[:, None]) / A[:, None]
    nu = np.sqrt(np.sum(u * u, axis=1))
    uh = u / nu[:, None]
    uhw = np.sum(uh * w, axis=1)
    ud = (w - uh * uhw[:, None]) / nu[:, None]
    X = np.sum(ud * d, axis=1) + np.sum(uh * dd, axis=1)
    k = np.sum(uh * d, axis=1)
    up = uh - d * k[:, None]
    s = np.sqrt(np.sum(up * up, axis=1) + eps_a**2)
    alpha_dot = X / s
    mach_dot = Ad / sos - A * sos_dot / sos**2
    CL_dot = CL_mach * mach_dot + CL_alpha * alpha_dot
    if not partials:
        return mach_dot, alpha_dot, CL_dot

    Pd = _proj(d)
    D_dV = Pd / A[:, None, None]                              # dd/dV
    dAd_dV = _outer_rows(Vd, D_dV)                            # (n,3)
    dAd_dVd = d
    ddd_dVd = Pd / A[:, None, None]
    ddd_dV = (-(Ad[:, None, None] * D_dV) - d[:, :, None] * dAd_dV[:, None, :]
              - dd[:, :, None] * d[:, None, :]) / A[:, None, None]
    U = _proj(uh) / nu[:, None, None]                         # duh/du
    dud_dw = U
    dud_du = ((-uhw[:, None, None] * U - uh[:, :, None] * _outer_rows(w, U)[:, None, :]) / nu[:, None, None]
              - ud[:, :, None] * uh[:, None, :] / nu[:, None, None])
    dX_du = _outer_rows(d, dud_du) + _outer_rows(dd, U)
    dX_dw = _outer_rows(d, dud_dw)
    dX_dV = _outer_rows(ud, D_dV) + _outer_rows(uh, ddd_dV)
    dX_dVd = _outer_rows(uh, ddd_dVd)
    dup_du = np.einsum("nij,njk->nik", Pd, U)
    dup_dV = -(d[:, :, None] * _outer_rows(uh, D_dV)[:, None, :] + k[:, None, None] * D_dV)
    ds_du = _outer_rows(up, dup_du) / s[:, None]
    ds_dV = _outer_rows(up, dup_dV) / s[:, None]
    inv_s = (1.0 / s)[:, None]
    xs2 = (X / s**2)[:, None]
    J = {}
    J["alpha_dot", "u"] = dX_du * inv_s - xs2 * ds_du
    J["alpha_dot", "w"] = dX_dw * inv_s
    J["alpha_dot", "v_rel"] = dX_dV * inv_s - xs2 * ds_dV
    J["alpha_dot", "v_rel_dot"] = dX_dVd * inv_s
    J["mach_dot", "v_rel"] = dAd_dV / sos[:, None] - (sos_dot / sos**2)[:, None] * d
    J["mach_dot", "v_rel_dot"] = dAd_dVd / sos[:, None]
    J["mach_dot", "sos"] = -Ad / sos**2 + 2.0 * A * sos_dot / sos**3
    J["mach_dot", "sos_dot"] = -A / sos**2
    for wrt in ("u", "w", "v_rel", "v_rel_dot"):
        J["CL_dot", wrt] = CL_alpha[:, None] * J["alpha_dot", wrt]
    for wrt in ("v_rel", "v_rel_dot"):
        J["CL_dot", wrt] = J["CL_dot", wrt] + CL_mach[:, None] * J["mach_dot", wrt]
    for wrt in ("sos", "sos_dot"):
        J["CL_dot", wrt] = CL_mach * J["mach_dot", wrt]
    J["CL_dot", "CL_mach"] = mach_dot
    J["CL_dot", "CL_alpha"] = alpha_dot
    return mach_dot, alpha_dot, CL_dot, J


class LiftRateComp(om.ExplicitComponent):
    """dC_L/dt along the trajectory for seed eq. (4): the chain rule through Mach and alpha.

    C_L_dot = dC_L/dM * M_dot + dC_L/dalpha * alpha_dot, with M_dot and alpha_dot the exact time
    derivatives of the Mach number and of alpha (seed eqs. 5, 7, 9) given the rates of the relative air
    velocity (V_tot_dot = v_air_dot - v_dot: wind shear, planet rotation and the vehicle's acceleration),
    of the thrust direction (u_dot = w) and of the speed of sound. The regularisations match
    `RelativeAirflowComp` (eps_v on |V_tot|, eps_a on sin(alpha)).
    """

    def initialize(self):
        self.options.declare("num_nodes", types=int, desc="number of nodes")
        self.options.declare("eps_v", types=float, default=1e-3,
                             desc="airspeed regularisation, m/s (as in RelativeAirflowComp)")
        self.options.declare("eps_a", types=float, default=1e-6,
                             desc="sin(alpha) regularisation, - (as in RelativeAirflowComp)")

    def setup(self):
        nn = self.options["num_nodes"]
        vec = (nn, 3)
        self.add_input("v_rel", shape=vec, units="m/s", desc="relative air velocity V_tot = v_air - v")
        self.add_input("v_air_dot", shape=vec, units="m/s**2", desc="time derivative of the ECI air velocity")
        self.add_input("v_dot", shape=vec, units="m/s**2", desc="vehicle ECI acceleration")
        self.add_input("u", shape=vec, units=None, desc="thrust direction")
        self.add_input("w", shape=vec, units="1/s", desc="rate of the thrust direction, du/dt")
        self.add_input("sos", shape=(nn,), units="m/s", desc="speed of sound")
        self.add_input("sos_dot", shape=(nn,), units="m/s**2", desc="time derivative of the speed of sound")
        self.add_input("CL_mach", shape=(nn,), units=None, desc="dC_L/dM")
        self.add_input("CL_alpha", shape=(nn,), units="1/rad", desc="dC_L/dalpha")
        self.add_output("mach_dot", shape=(nn,), units="1/s", desc="time derivative of the Mach number")
        self.add_output("alpha_dot", shape=(nn,), units="rad/s", desc="time derivative of alpha")
        self.add_output("CL_dot", shape=(nn,), units="1/s", desc="time derivative of C_L")
        ar = np.arange(nn)
        r3, c3 = np.repeat(ar, 3), np.arange(3 * nn)
        for of, wrts in (("alpha_dot", ("u", "w", "v_rel", "v_air_dot", "v_dot")),
                         ("mach_dot", ("v_rel", "v_air_dot", "v_dot")),
                         ("CL_dot", ("u", "w", "v_rel", "v_air_dot", "v_dot"))):
            for wrt in wrts:
                self.declare_partials(of, wrt, rows=r3, cols=c3)
        for of, wrts in (("mach_dot", ("sos", "sos_dot")), ("CL_dot", ("sos", "sos_dot", "CL_mach", "CL_alpha"))):
            for wrt in wrts:
                self.declare_partials(of, wrt, rows=ar, cols=ar)

    def _eval(self, inputs, partials):
        o = self.options
        return lift_rate(inputs["v_rel"], inputs["v_air_dot"] - inputs["v_dot"], inputs["u"], inputs["w"],
                         inputs["sos"], inputs["sos_dot"], inputs["CL_mach"], inputs["CL_alpha"],
                         o["eps_v"], o["eps_a"], partials=partials)

    def compute(self, inputs, outputs):
        outputs["mach_dot"], outputs["alpha_dot"], outputs["CL_dot"] = self._eval(inputs, False)

    def compute_partials(self, inputs, partials):
        J = self._eval(inputs, True)[3]
        for (of, wrt), val in J.items():
            if wrt == "v_rel_dot":
                partials[of, "v_air_dot"] = val.ravel()
                partials[of, "v_dot"] = -val.ravel()
            else:
                partials[of, wrt] = val.ravel()
