"""EIF adaptive aero sampling and the fidelity ladder (seed Secs. IV, V, VI).

Three layers, each usable alone:

* **Surrogates of a mission** (seed Sec. VI.A-B): `aero_source` (the "expensive" data source of
  ``[surrogates.aero]``: seed eqs. 13-14 or a CSV of runs), `initial_surrogate` (an `AeroSurrogate` on a
  seeded Latin hypercube of ``initial_samples`` points over the mission's sample box, 50 over
  0 < M < 3, 0 < alpha < 10 deg in the seed), `wind_model` (`KrigingWindProfile` of the sounding, or the
  spline table) and `kriging_aero_factory` (the ``aero_factory`` of `trajectory.build_problem`).
* **The EIF outer loop** (seed Sec. IV, eq. 12): `path_eif_along` evaluates EIF(-q, s') of C_D and C_L
  along an optimal path (each node's Mach, alpha and q; the path densified linearly in time within each
  phase, so the maximum is that of a 1-D function of time: no GA), `select_samples` picks the next
  sample(s) at the largest local maxima, rejecting points closer than ``min_distance`` to a sample, and
  `adaptive_sampling` runs optimise -> EIF -> sample -> refit -> re-optimise on the SAME `om.Problem`:
  the `AeroSurrogate` is refit in place (`KrigingAeroComp` reads it at its next compute) and the driver
  restarts from the current optimum. It stops when the budget is spent, the largest EIF is below
  ``eif_tol`` or no admissible candidate is left; every iteration's samples, surrogate quality and
  optimum are kept (`EIFIteration`).
* **The ladder** (seed Sec. V): `run_ladder` solves the ``[[ladder]]`` levels in order, each on a new
  problem warm started from the previous level's optimum (`trajectory.set_initial_guess`), the last one
  with adaptive sampling, and returns a `LadderResult` whose ``solution.extra`` carries ``levels`` and
  ``eif_history`` (passed to summary.json by results.py). By default (``drop_levels``) it first solves the top
  level from the starting guess (`probe_level`, at most `PROBE_MAX_ITER` iterations) and skips the levels
  below it when that converges (skipped levels are ``levels`` entries with ``skipped`` and ``why``);
  ``drop_levels=False`` runs every level in order; ``presample`` takes EIF samples on the cheaper levels'
  optima (off: `PRESAMPLE`).

Which EIF picks the sample (decision)
-------------------------------------
One expensive analysis (a CFD run) gives C_D and C_L at once, so one (M, alpha) is chosen for both.
Both arguments of EIF are made dimensionless: f = -q/q_max (`eif.path_eif`) and s'_k divided by the
spread (standard deviation) of coefficient k's samples, so EIF_k = EIF(-q/q_max, s'_k / std(C_k samples))
and the two coefficients are comparable. The selection criterion is their sum,
``combined = EIF_CD + EIF_CL``; ``eif_tol`` applies to its maximum.

Truth
-----
When the source has exact functions (`AeroDataSource.truth`: seed eqs. 13-14 for the analytic source, the
user's function for ``source = "python"``), every iteration also records the surrogate's error against
them along the path (RMS and q-weighted), which a command (CFD) or table source cannot give; a level with
``aero = "source"`` flies them (`surrogates.source_aero`), the reference optimum of `bench/adaptive.py`
and `bench/adaptive_criteria.py`.

Where samples go (issue #14)
----------------------------
``[adaptive] min_q_fraction``: no sample where q < that fraction of the path's max q (`admissible`).
``[adaptive] criterion = "sensitivity"``: instead of the EIF, the score |dJ/dCD(t)| s'_CD + |dJ/dCL(t)| s'_CL
with dJ/dC the optimum's sensitivity to the aero coefficients at each node (`aero_sensitivities`: IPOPT's
multipliers and OpenMDAO's totals with respect to the aero outputs; `sensitivity_scores`); docs/method.md.

Modules (this package only re-exports them; every name is importable as ``mdo_ascent.adaptive.X``):

* `sources`: the surrogates of a mission (`aero_source`, `initial_surrogate`, `wind_model`,
  `kriging_aero_factory`);
* `eif_path`: EIF along the path, the sample selection and the surrogate's quality (`path_eif_along`,
  `select_samples`, `admissible`, `surrogate_quality`);
* `sensitivity`: the "sensitivity" criterion (`aero_sensitivities`, `sensitivity_scores`);
* `sampling`: the EIF loop on one problem (`adaptive_sampling`, `EIFIteration`) and the samples on a
  cheaper level's optimum (`presample`);
* `levels`: the levels and how each is solved (`level_mission`, `build_level_problem`, `select_levels`,
  `ladder_plan`, `probe_level`, `INTERMEDIATE_IPOPT`, `LEVEL_MU_INIT`, `PROBE_MAX_ITER`, `PRESAMPLE`);
* `ladder`: `run_ladder`;
* `final`: the solve on an adaptive level's own grid after its coarse EIF loop, its problem built beside the
  loop (`FINAL_IPOPT`: its own IPOPT options);
* `records`: what it returns, `LevelResult`, `SkippedLevel`, `LadderResult`.

A module's functions call each other directly: to replace one for a whole run (a test's monkeypatch), patch
it where it is looked up, e.g. ``mdo_ascent.adaptive.ladder.initial_surrogate`` for `run_ladder`.
"""
from ..surrogates import KrigingAeroComp  # noqa: F401 - importable from here as before
from .ladder import (LadderResult, LevelResult, SkippedLevel, _failed_samples, _honest_summary,  # noqa: F401
                     _hopeless, _run_ladder, run_ladder)
from .final import FINAL_IPOPT  # noqa: F401
from .levels import (INTERMEDIATE_IPOPT, INTERMEDIATE_MAX_ITER, INTERMEDIATE_SEGMENTS, LEVEL_MU_INIT,  # noqa: F401
                     PRESAMPLE, PROBE_MAX_ITER, LevelPlan, _check_segments, _level_segments, _phases_before_setup,
                     blas_threads, build_level_problem, intermediate_settings, ladder_plan, level_grids,
                     level_mission, probe_level, same_nlp, select_levels, stability_applied)
from .eif_path import (EIFPath, _box_scale, _densify, _distances, _eif, _truth_of, _unique_time,  # noqa: F401
                   admissible, analytic_truth, coefficient_scales, path_eif_along, select_samples,
                   surrogate_quality)
from .sampling import (WARM_MULTIPLIERS, EIFIteration, _optimum_text, _take_samples,  # noqa: F401
                       _trajectory_module, adaptive_sampling, presample)
from .sensitivity import AeroSensitivity, _aero_components, aero_sensitivities, sensitivity_scores  # noqa: F401
from .sources import (AERO_RUNS, COEFFICIENTS, aero_bounds, aero_runs_dir, aero_source,  # noqa: F401
                      initial_surrogate, kriging_aero_factory, wind_model)
