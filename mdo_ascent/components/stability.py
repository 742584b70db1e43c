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
