"""Generate the fictional but representative balloon wind profile shipped with mdo_ascent.

Seed paper Sec. III.B / Fig. 3: samples every 0.25 km from the surface to 22 km. This profile has light
winds at the surface, a jet-stream maximum of ~47 m/s near 11.5 km, weaker stratospheric winds above, and a
mostly westerly direction veering (turning clockwise) with altitude from south-westerly at the surface.
Small, seeded, correlated sample-to-sample structure makes it look like a real sounding; the output is
reproducible bit for bit.

Usage (from the repository root):
    python problems/data/make_wind_profile.py [output.csv]
default output: mdo_ascent/data/wind_profile_representative.csv
"""
from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

SEED = 20070423
DEFAULT_OUT = Path(__file__).resolve().parents[2] / "mdo_ascent" / "data" / "wind_profile_representative.csv"


def _correlated_noise(rng, n, sigma, corr):
    """AR(1) noise with standard deviation sigma and lag-one correlation corr."""
    e = rng.normal(size=n)
    out = np.empty(n)
    out[0] = e[0]
    for k in range(1, n):
        out[k] = corr * out[k - 1] + np.sqrt(1.0 - corr * corr) * e[k]
    return sigma * out


def make_profile(seed=SEED):
    """Return (altitude_km, speed_m_s, direction_deg) arrays."""
    rng = np.random.default_rng(seed)
    h = np.round(np.arange(0.0, 22.0 + 1e-9, 0.25), 2)
    n = h.size
    # speed: light surface wind growing through the boundary layer, Gaussian jet at 11.5 km, weak stratosphere
    speed = (2.5 + 3.0 * (1.0 - np.exp(-h / 0.8))
             + 40.5 * np.exp(-0.5 * ((h - 11.5) / 3.2) ** 2)
             + 4.0 * (h / 22.0) ** 2)
    speed = speed + _correlated_noise(rng, n, 1.2, 0.6)
    speed = np.maximum(speed, 0.5)
    # direction (meteorological, FROM): south-westerly (230 deg) at the surface veering to ~285 deg aloft;
    # more scatter where the wind is light
    direction = 230.0 + 55.0 * np.tanh(h / 7.0)
    direction = direction + _correlated_noise(rng, n, 1.0, 0.5) * (2.0 + 40.0 / (speed + 4.0))
    direction = np.mod(direction, 360.0)
    return h, speed, direction


def write_csv(path, h, speed, direction):
    lines = ["altitude_km,speed_m_s,direction_deg"]
    lines += [f"{a:.2f},{s:.2f},{d:.1f}" for a, s, d in zip(h, speed, direction)]
    Path(path).write_text("\n".join(lines) + "\n")


def main(argv=None):
    argv = sys.argv[1:] if argv is None else argv
    out = Path(argv[0]) if argv else DEFAULT_OUT
    h, speed, direction = make_profile()
    write_csv(out, h, speed, direction)
    k = int(np.argmax(speed))
    print(f"wrote {out}: {h.size} samples, max {speed[k]:.1f} m/s at {h[k]:.2f} km")


if __name__ == "__main__":
    main()
