"""mdo_ascent.guess: the simulated (dynamically consistent) initial guess."""
from pathlib import Path

import numpy as np
import pytest

from mdo_ascent import guess as G
from mdo_ascent import trajectory as T
from mdo_ascent.mission import load_mission

ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def delta3():
    m = load_mission(ROOT / "problems" / "delta3_gto.toml")
    m.constraints.vertical_liftoff = False
    return m


@pytest.fixture(scope="module")
def delta3_guess(delta3):
    ts = G.simulated_guess(delta3)
    assert ts is not None
    return ts


def _max_scaled_defect(prob):
    """Largest driver-scaled collocation defect of a problem after run_model."""
    cons = prob.driver.get_constraint_values(driver_scaling=True)
    return max(float(np.max(np.abs(v))) for k, v in cons.items() if "collocation_constraint.defects" in k)


def test_above_ground_unit_u_and_exact_mass(delta3, delta3_guess):
    ts, plans = delta3_guess, T.plan_phases(delta3)
    rad = np.sqrt(np.sum(ts["r"] ** 2, axis=1))
    assert rad.min() >= delta3.planet.radius + delta3.launch.altitude - G.GROUND_MARGIN
    # w is tangent to the unit sphere; |u| drifts only by the integration error (measured 1.0e-4)
    np.testing.assert_allclose(np.sqrt(np.sum(ts["u"] ** 2, axis=1)), 1.0, atol=1e-3)
    assert [p.name for p in plans] == list(dict.fromkeys(ts["phase"]))
    for p in plans:           # the integrated mass is the plan's: constant flow from the nominal start mass
        sel = ts["phase"] == p.name
        np.testing.assert_allclose(ts["m"][sel], p.m_start - p.mdot * (ts["time"][sel] - p.t_start), rtol=1e-6)
    r0, v0, u0 = T.launch_state(delta3)
    np.testing.assert_allclose(ts["r"][0], r0)
    np.testing.assert_allclose(ts["v"][0], v0)


def test_ends_near_the_target_orbit(delta3_guess):
    miss = delta3_guess["miss"]
    assert abs(miss["radius_rel"]) < 0.01          # measured 0.4 % (24 km above the insertion radius)
    assert abs(miss["speed_rel"]) < 0.1            # measured -6.7 % of the GTO speed at that radius


def test_defects_much_smaller_than_the_kinematic_guess(delta3, delta3_guess):
    prob = T.build_problem(delta3, num_segments=5, name="test_guess_defects")
    prob.final_setup()
    prob.run_model()
    kinematic = _max_scaled_defect(prob)
    T.set_initial_guess(prob, delta3, delta3_guess)
    prob.run_model()
    simulated = _max_scaled_defect(prob)
    prob.cleanup()
    assert kinematic > 0.3                         # measured 0.51 (phase 4 velocity defects)
    assert simulated < 0.1                         # measured 0.04 (u at the phase 4 start)
    assert simulated < 0.25 * kinematic


def test_crash_or_miss_returns_none(delta3, monkeypatch):
    monkeypatch.setattr(G, "MAX_RADIUS_ERROR", 0.0)           # any miss is too large
    assert G.simulated_guess(delta3) is None
    monkeypatch.undo()

    def down(r, v, f, a_thrust, ref_vals, h_hat, omega=G.TRACK_OMEGA):
        d = -r / np.sqrt(r @ r) + 0.5 * h_hat                # thrust toward the ground (not antiparallel
        return d / np.sqrt(d @ d)                              # to the vertical u0: the lag would not turn)
    monkeypatch.setattr(G, "steering_direction", down)
    assert G.simulated_guess(delta3) is None


def test_lag_rate_is_tangent():
    rng = np.random.default_rng(3)
    for _ in range(5):
        u = rng.standard_normal(3)
        u /= np.sqrt(u @ u)
        w = G.lag_rate(u, rng.standard_normal(3), 4.0)
        assert abs(w @ u) < 1e-14


def test_perturbed_automatic_guess_is_small_reproducible_and_restored(delta3):
    """The benchmarks' ensemble perturbation: r and v within a few 1e-7 of the automatic guess, the same for
    the same seed, another for another seed, the original function back after the block (even on error)."""
    plans = T.plan_phases(delta3)
    base = T.automatic_guess(delta3, plans)
    original = T.automatic_guess
    with G.perturbed_automatic_guess(3):
        a, b = T.automatic_guess(delta3, plans), T.automatic_guess(delta3, plans)
    with G.perturbed_automatic_guess(4):
        c = T.automatic_guess(delta3, plans)
    assert T.automatic_guess is original
    for key in ("r", "v"):
        rel = np.abs(a[key] / base[key] - 1.0)[base[key] != 0]
        assert 0.0 < rel.max() < 1e-6
        assert np.array_equal(a[key], b[key]) and not np.array_equal(a[key], c[key])
    assert np.array_equal(a["m"], base["m"])
    with pytest.raises(RuntimeError), G.perturbed_automatic_guess(1):
        raise RuntimeError("solve failed")
    assert T.automatic_guess is original


def test_perturbed_automatic_guess_covers_the_reentry_guesses():
    """The reentry's interpolated and flown automatic guesses are perturbed the same way (r, v by a few 1e-7,
    the controls untouched) and restored after the block."""
    from mdo_ascent import reentry as R
    m = load_mission(ROOT / "problems" / "shuttle_reentry.toml")
    originals = (R.automatic_guess, R.simulated_guess)
    base = R.automatic_guess(m, n=7)
    with G.perturbed_automatic_guess(5):
        a = R.automatic_guess(m, n=7)
        assert R.simulated_guess is not originals[1]
    assert (R.automatic_guess, R.simulated_guess) == originals
    for key in ("r", "v"):
        rel = np.abs(a[key] / base[key] - 1.0)[base[key] != 0]
        assert 0.0 < rel.max() < 1e-6
    assert np.array_equal(a["alpha"], base["alpha"]) and np.array_equal(a["time"], base["time"])
