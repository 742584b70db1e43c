#!/usr/bin/env python3
"""A stand-in "CFD code" for ``[surrogates.aero] source = "command"`` (problems/stand_in_cfd.toml).

Run as ``python stand_in_cfd.py MACH ALPHA_DEG RUN_DIR [--sleep S] [--fail-above-mach M] [--hang-above-mach M]``:
it computes C_D and C_L of a second aerodynamic truth, written independently of the seed's eqs. 13-14,
and writes ``RUN_DIR/aero_result.json`` = ``{"CD": ..., "CL": ...}`` (the result file the mission's command
must write). Replace the body of `aero` by a call to your own solver: read MACH and ALPHA_DEG, run it in
RUN_DIR (the only place it should write), write the two numbers.

The truth (`aero`, also usable as ``source = "python"``, ``function = "stand_in_cfd:aero"``):

* drag: a zero-lift drag with a transonic drag rise (a Gaussian bump centred at M 1.05 on a subsonic
  level that falls off supersonically), plus induced/cross-flow drag growing with alpha (1.4 sin^2 alpha);
* lift: a lift-curve slope with a smoothed Prandtl-Glauert peak at M 1, times sin alpha cos alpha, plus
  a Newtonian cross-flow term 2 sin^2 alpha cos alpha (non-linear in alpha).

numpy only, complex-step safe (``aero = "source"`` differentiates it by complex step).
"""
import json
import sys
import time
from pathlib import Path

import numpy as np


def aero(mach, alpha):
    """(CD, CL) at arrays of Mach and angle of attack alpha in rad."""
    mach = np.asarray(mach)
    alpha = np.asarray(alpha)
    sa, ca = np.sin(alpha), np.cos(alpha)
    cd0 = 0.22 + 0.30 * np.exp(-((mach - 1.05) / 0.22) ** 2) + 0.08 / (1.0 + mach * mach)
    cd = cd0 + 1.4 * sa * sa
    cla = 2.5 / ((mach * mach - 1.0) ** 2 + 0.25) ** 0.25
    cl = cla * sa * ca + 2.0 * sa * sa * ca
    return cd, cl


def main(argv):
    args = list(argv)
    opts = {}
    for flag in ("--sleep", "--fail-above-mach", "--hang-above-mach"):
        if flag in args:
            i = args.index(flag)
            opts[flag] = float(args[i + 1])
            del args[i:i + 2]
    if len(args) != 3:
        print("usage: stand_in_cfd.py MACH ALPHA_DEG RUN_DIR [--sleep S]", file=sys.stderr)
        return 2
    mach, alpha_deg, run_dir = float(args[0]), float(args[1]), Path(args[2])
    if mach > opts.get("--hang-above-mach", np.inf):
        time.sleep(3600.0)                              # a job that never finishes (tests: the timeout)
    if mach > opts.get("--fail-above-mach", np.inf):
        print(f"solver diverged at M {mach}", file=sys.stderr)
        return 3
    time.sleep(opts.get("--sleep", 0.0))
    cd, cl = aero(mach, np.radians(alpha_deg))
    (run_dir / "aero_result.json").write_text(json.dumps({"CD": float(cd), "CL": float(cl)}) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
