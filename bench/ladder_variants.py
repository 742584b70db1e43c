"""Does the fidelity ladder converge where a cold start does not? Levels 1-4 vs level 4 cold, on variants of
the seed case with tighter constraints.

    python bench/ladder_variants.py [--segments N] [--variants LIST] [--seeds LIST] [--no-drop] [--probe-iter N]
                                    [--json FILE]

For each variant of problems/seed_two_stage.toml (``qa=X``: q*alpha limit X kPa*deg instead of 150;
``w=X``: stability limit W <= X instead of 1; ``ax=X``: axial limit X g; ``+`` combines), runs

* the ladder: levels 1-4 (`adaptive.run_ladder(levels=[1, 2, 3, 4])`: levels 1-3 on 3 segments with the
  intermediate exit, level 4 on ``--segments``, warm started; by default level 4 is probed first from the
  automatic guess, at most `adaptive.PROBE_MAX_ITER` iterations, and levels 1-3 are skipped when it
  converges: ``--no-drop`` runs every level, ``--probe-iter`` sets the cap), and
* cold: level 4 alone from the automatic guess on the same grid,

both with the mission's optimizer settings (IPOPT, max_iter 500), and prints converged / iterations / wall
time / final mass per run. Level 4 has all of level 5's physics and constraints on the initial 50-LHS
surfaces; the EIF loop is left out (bench/adaptive.py measures it). ``--seeds``: perturb the automatic
guess (r, v x (1 + 1e-7 N(0, 1)), numpy seed; 0: unperturbed) to see how much of a result is the chaos of
the L-BFGS iteration counts (docs/method.md). BLAS is limited to one thread.
"""
import os

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")     # before NumPy: the Kriging solves are tiny

import argparse                                         # noqa: E402
import contextlib                                       # noqa: E402
import copy                                             # noqa: E402
import dataclasses                                      # noqa: E402
import json                                             # noqa: E402
import time                                             # noqa: E402
from pathlib import Path                                # noqa: E402

from mdo_ascent import adaptive as A                    # noqa: E402
from mdo_ascent.guess import perturbed_automatic_guess  # noqa: E402
from mdo_ascent.mission import load_mission             # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
SEED = ROOT / "problems" / "seed_two_stage.toml"
DEFAULT_VARIANTS = "qa=150,qa=60,qa=20,w=0.3,w=0.1,qa=30+w=0.3"


def variant_mission(base, text):
    """The seed mission with the constraint changes of ``text`` (e.g. 'qa=30+w=0.3')."""
    m = copy.deepcopy(base)
    for item in text.split("+"):
        key, _, val = item.partition("=")
        x = float(val)
        if key == "qa":                 # kPa*deg, relative to the file's limit (stored in Pa*rad)
            m.constraints.max_q_alpha = base.constraints.max_q_alpha * x / 150.0
        elif key == "w":
            m.constraints.stability = [dataclasses.replace(s, w_max=x) for s in m.constraints.stability]
        elif key == "ax":
            m.constraints.max_axial_g = x
        else:
            raise SystemExit(f"unknown variant key {key!r} in {text!r} (qa, w or ax)")
    return m


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--segments", type=int, default=0, help="segments per phase of level 4 (0: the mission's, 10)")
    ap.add_argument("--variants", default=DEFAULT_VARIANTS, help=f"comma-separated (default {DEFAULT_VARIANTS})")
    ap.add_argument("--seeds", default="0", help="comma-separated perturbation seeds (0: the automatic guess)")
    ap.add_argument("--no-drop", action="store_true",
                    help="the ladder runs every level (run_ladder drop_levels=False: no probe of level 4 first)")
    ap.add_argument("--probe-iter", type=int, default=A.PROBE_MAX_ITER,
                    help=f"iteration cap of the ladder's probe (run_ladder probe_max_iter, default {A.PROBE_MAX_ITER})")
    ap.add_argument("--json", default=None, help="write the results as JSON here")
    args = ap.parse_args(argv)
    base = load_mission(SEED)
    nseg = args.segments or base.grid.num_segments
    ladder_levels = list(range(1, len(base.ladder)))            # 1-4: everything but the adaptive level
    top = len(base.ladder) - 1
    seeds = [int(s) for s in args.seeds.split(",")]
    print(f"seed case, level 4 on {nseg} segments per phase, {base.optimizer.name} max_iter "
          f"{base.optimizer.max_iter}, seeds {seeds}", flush=True)
    rows = []
    with A.blas_threads(1):
        source = A.aero_source(base)
        surr50 = A.initial_surrogate(base, source)
        wind = A.wind_model(base)
        for variant in args.variants.split(","):
            mission = variant_mission(base, variant)
            for seed in seeds:
                row = {"variant": variant, "seed": seed}
                for label, levels in (("ladder", ladder_levels), ("cold", [top])):
                    t0 = time.perf_counter()
                    with perturbed_automatic_guess(seed) if seed else contextlib.nullcontext():
                        res = A.run_ladder(mission, levels=levels, num_segments=nseg, surrogate=copy.deepcopy(surr50),
                                           source=source, wind=wind, name=f"variants_{label}_{len(rows)}",
                                           drop_levels=not args.no_drop, probe_max_iter=args.probe_iter)
                    recs = res.solution.extra["levels"]
                    row[label] = {"converged": res.solution.converged,
                                  "nlp_iterations": sum(r["nlp_iterations"] for r in recs),
                                  "wall_time_s": time.perf_counter() - t0,
                                  "final_mass_kg": res.solution.final_mass,
                                  "skipped": [r["name"] for r in recs if r.get("skipped")],
                                  "probe_iterations": sum(r.get("probe", {}).get("nlp_iterations", 0) for r in recs)}
                rows.append(row)
                lad, cold = row["ladder"], row["cold"]
                print(f"  {variant} seed {seed}: ladder {'converged' if lad['converged'] else 'NOT converged'} "
                      f"{lad['nlp_iterations']} it {lad['wall_time_s']:.1f} s; cold "
                      f"{'converged' if cold['converged'] else 'NOT converged'} {cold['nlp_iterations']} it "
                      f"{cold['wall_time_s']:.1f} s"
                      + (f"; the ladder skipped {len(lad['skipped'])} level(s) (probe converged)" if lad["skipped"]
                         else f"; the ladder's failed probe: {lad['probe_iterations']} it" if lad["probe_iterations"]
                         else ""), flush=True)
    print()
    print("Levels 1-4 (ladder) vs level 4 cold from the automatic guess")
    print(f"| {'variant':14s} | seed | {'ladder it':>9s} | {'ladder s':>8s} | {'ladder kg':>9s} | "
          f"{'cold it':>7s} | {'cold s':>7s} | {'cold kg':>9s} | wall ratio |")
    print(f"|{'-' * 16}|------|{'-' * 11}|{'-' * 10}|{'-' * 11}|{'-' * 9}|{'-' * 9}|{'-' * 11}|------------|")

    def cell(r, key, fmt):
        txt = format(r[key], fmt)
        return txt if r["converged"] else f"{txt}*"

    for row in rows:
        lad, cold = row["ladder"], row["cold"]
        print(f"| {row['variant']:14s} | {row['seed']:4d} | {cell(lad, 'nlp_iterations', 'd'):>9s} | "
              f"{lad['wall_time_s']:8.1f} | {cell(lad, 'final_mass_kg', '.1f'):>9s} | "
              f"{cell(cold, 'nlp_iterations', 'd'):>7s} | {cold['wall_time_s']:7.1f} | "
              f"{cell(cold, 'final_mass_kg', '.1f'):>9s} | {lad['wall_time_s'] / cold['wall_time_s']:10.2f} |")
    n_lad = sum(r["ladder"]["converged"] for r in rows)
    n_cold = sum(r["cold"]["converged"] for r in rows)
    only = [f"{r['variant']} (seed {r['seed']})" for r in rows if r["ladder"]["converged"] and not r["cold"]["converged"]]
    print(f"(* not converged) converged: ladder {n_lad}/{len(rows)}, cold {n_cold}/{len(rows)}; "
          f"ladder only: {', '.join(only) or 'none'}; total wall ladder "
          f"{sum(r['ladder']['wall_time_s'] for r in rows):.1f} s, cold {sum(r['cold']['wall_time_s'] for r in rows):.1f} s")
    if args.json:
        Path(args.json).write_text(json.dumps({"segments": nseg, "rows": rows}, indent=1, default=float))
    return rows


if __name__ == "__main__":
    main()
