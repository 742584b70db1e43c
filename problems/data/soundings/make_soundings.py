"""Generate the fictional day-of-launch balloon soundings of problems/data/soundings/ (12 CSV files).

Each is a perturbation of the shipped representative profile (mdo_ascent/data/wind_profile_representative.csv,
seed paper Fig. 3: 0-22 km every 0.25 km): the whole profile scaled or rotated, the jet moved, seeded
correlated noise (a later balloon of the same day), and four with a shear layer of growing strength near the
altitude of maximum dynamic pressure (10-14 km for the seed two-stage vehicle). ALL DATA ARE FICTIONAL.

A shear layer ``(h0, sigma, dv, turn)`` adds a narrow jet: a Gaussian bump of ``dv`` m/s in speed and
``turn`` deg in direction centred on h0 km with standard deviation ``sigma`` km, so the wind shears on both
flanks (peak shear about 0.61 dv / sigma) and is back to the base profile well below the top sample (a
step would change the direction held above the sounding, the circular mean of all samples, and shear the
wind again in the blend band above 22 km). The violent one (s12: +70 m/s and 40 deg in a layer of
sigma 0.35 km, ~120 m/s per km) is far beyond a real sounding: it exists to be a NO-GO on the stability
criterion (on a 4-segment grid it falls between the collocation nodes: the dense check sees it).

Usage (from the repository root):
    python problems/data/soundings/make_soundings.py [output_dir]
The output is reproducible bit for bit.
"""
from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
BASE = HERE.parents[2] / "mdo_ascent" / "data" / "wind_profile_representative.csv"
SEED = 20070424

#: name -> (speed factor, direction offset deg, jet shift km, noise sigma m/s, shear layers)
SOUNDINGS = {
    "s01_nominal": (1.00, 0.0, 0.0, 0.0, []),
    "s02_light": (0.60, 0.0, 0.0, 0.8, []),
    "s03_strong": (1.35, 0.0, 0.0, 0.8, []),
    "s04_veered": (1.00, 25.0, 0.0, 0.8, []),
    "s05_backed": (1.00, -25.0, 0.0, 0.8, []),
    "s06_later_balloon_a": (1.05, 5.0, 0.0, 1.5, []),
    "s07_later_balloon_b": (0.95, -5.0, 0.0, 1.5, []),
    "s08_jet_low": (1.10, 0.0, -2.0, 0.8, []),
    "s09_jet_high": (1.10, 0.0, 2.0, 0.8, []),
    "s10_shear_moderate": (1.00, 0.0, 0.0, 0.8, [(12.0, 1.5, 25.0, 15.0)]),
    "s11_shear_strong": (1.00, 0.0, 0.0, 0.8, [(12.0, 1.0, 50.0, 30.0)]),
    "s12_shear_violent": (1.00, 0.0, 0.0, 0.8, [(12.0, 0.35, 70.0, 40.0)]),
}


def read_base(path=BASE):
    """(altitude_km, speed_m_s, direction_deg) of the representative profile."""
    data = np.loadtxt(path, delimiter=",", skiprows=1)
    return data[:, 0], data[:, 1], data[:, 2]


def _noise(rng, n, sigma, corr=0.7):
    e = rng.normal(size=n)
    out = np.empty(n)
    out[0] = e[0]
    for k in range(1, n):
        out[k] = corr * out[k - 1] + np.sqrt(1.0 - corr * corr) * e[k]
    return sigma * out


def make(name, h, speed, direction, rng):
    """One perturbed sounding (altitude_km, speed_m_s, direction_deg)."""
    factor, turn, shift, sigma, layers = SOUNDINGS[name]
    s = np.interp(h - shift, h, speed) if shift else speed.copy()
    s = factor * s + _noise(rng, h.size, sigma)
    d = direction + turn + _noise(rng, h.size, 2.0 * sigma)
    for h0, sigma, dv, dturn in layers:
        bump = np.exp(-0.5 * ((h - h0) / sigma) ** 2)
        s = s + dv * bump
        d = d + dturn * bump
    return h, np.maximum(s, 0.2), np.mod(d, 360.0)


def write_csv(path, h, speed, direction):
    lines = ["altitude_km,speed_m_s,direction_deg"]
    lines += [f"{a:.2f},{s:.2f},{d:.1f}" for a, s, d in zip(h, speed, direction)]
    Path(path).write_text("\n".join(lines) + "\n")


def main(argv=None):
    argv = sys.argv[1:] if argv is None else argv
    out = Path(argv[0]) if argv else HERE
    out.mkdir(parents=True, exist_ok=True)
    h, speed, direction = read_base()
    rng = np.random.default_rng(SEED)
    for name in SOUNDINGS:
        hh, s, d = make(name, h, speed, direction, rng)
        write_csv(out / f"{name}.csv", hh, s, d)
        print(f"wrote {out / name}.csv: max {s.max():.1f} m/s, max shear "
              f"{np.max(np.abs(np.diff(s) / np.diff(hh))):.1f} m/s per km")


if __name__ == "__main__":
    main()
