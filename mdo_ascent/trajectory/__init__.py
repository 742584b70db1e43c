"""The trajectory: one Dymos phase per mission phase, links, constraints, objective, guess, scaling, solve.

``build_problem(mission)`` turns a `mission.Mission` into an `om.Problem` holding a `dymos.Trajectory`:

* one phase per mission phase (burns and coasts), ODE `odes.AscentODE` with the phase's equivalent engine,
  transcription from ``mission.grid`` (Radau by default, Gauss-Lobatto, Birkhoff);
* states r, v, m, u (u the thrust-direction pseudostate), control w = du/dt (seed eqs. 1);
* links (seed eqs. 2): r, v, u continuous; m_end(a) - m_start(b) = mass dropped at the start of b (see
  `plan_phases`: dry mass plus leftover propellant, or a fixed initial mass where that is known);
  time continuous (only where it is not already fixed by the fixed durations before it);
* boundary conditions (seed sec. II.C): launch-site position on the rotating sphere, v0 = omega x r0,
  u0 = local vertical, m0 = gross mass; terminal orbit through `OrbitalElementsComp`;
* path constraints (seed sec. II.D) from ``mission.constraints``; objective: maximise the final mass (eq. 3);
* scaling derived from the mission's magnitudes (`scales`).

``set_initial_guess`` writes an automatic guess (radius and angle interpolated toward the target orbit, so
the guess never passes below ground) or a warm start from a previous `Solution`; ``solve`` runs the mesh
sequence (``mission.grid.num_segments`` then each of ``mission.grid.refine``, each warm started from the
last), integrates the optimal controls explicitly and returns a `solution.Solution`.

Modules (this package only re-exports them; every name is importable as ``mdo_ascent.trajectory.X``):

* `plan`: the phase plan (`PhasePlan`, `plan_phases`), the mission's magnitudes (`scales`), launch state,
  wind profile and each phase's ODE options;
* `constraints`: terminal orbit, stability criterion (seed eq. 4), sizing hooks (`sizing_inputs`,
  `final_index`, `final_mass_source`);
* `problem`: transcription, phases, links, driver (`build_problem`, `new_problem`, `TRAJECTORY_IPOPT`);
* `guess`: `automatic_guess`, `set_initial_guess` (and the warm start's `WARM_MU_INIT`);
* `extract`: `extract_solution`, `infeasibility_report`, `ideal_delta_v`;
* `simulate`: the explicit integration of the optimal controls (`simulate_solution`, `grid_verdict`);
* `dropped`: the spent stages propagated to the ground (`attach_dropped_stages`; with the simulation beside
  it: `attach_simulation_and_dropped_stages`);
* `run`: running a problem (`run_problem`) and the mesh sequence (`solve`).

A module's functions call each other directly: to replace one for a whole run (a test's monkeypatch), patch
it where it is looked up, e.g. ``mdo_ascent.trajectory.guess.automatic_guess`` for `set_initial_guess`.
"""
from ..flight import events as flight_events, flight_quantities, segment_bounds  # noqa: F401 - API
from ..odes import AscentODE  # noqa: F401
from ..solution import PhaseSummary, Solution  # noqa: F401
from .constraints import (_add_sized_drop, _add_stability, _add_terminal_constraints, _drops_mass,  # noqa: F401
                          _promote_sizing_inputs, _sized_duration, _sized_time, _stability_name,
                          final_index, final_mass_source, sizing_inputs, target_vectors)
from .dropped import attach_dropped_stages, attach_simulation_and_dropped_stages, dropped_stages  # noqa: F401
from .extract import (VERDICT_VIOLATION, _get, _is_terminal, extract_solution, ideal_delta_v,  # noqa: F401
                      infeasibility_report, terminal_summary)
from .guess import (WARM_MU_INIT, _insertion, _orbit_plane, _phase_series, automatic_guess,  # noqa: F401
                    set_initial_guess)
from .plan import (STABILITY_TIMESERIES_OUTPUTS, TIMESERIES_OUTPUTS, TRAJ, PhasePlan, _phase,  # noqa: F401
                   _phase_id, _pow10, final_mass_estimate, launch_state, ode_kwargs, plan_phases, scales,
                   stability_criteria, target_radius_speed, vertical_liftoff, wind_profile)
from .problem import (_ISSUED_NAMES, _TRANSCRIPTIONS, TRAJECTORY_IPOPT, AscentProblem, _make_driver,  # noqa: F401
                      _problem_name, build_problem, default_comm, make_transcription, new_problem, openmdao_work_dir,
                      unique_problem_name)
from .simulate import (SIMULATION_REL_TOL, SIMULATION_RTOL, _ODEEval, _segment_polynomials, attach_simulation,  # noqa: F401
                       grid_verdict, simulate_solution)
from .run import objective_value, run_problem, solve  # noqa: F401
