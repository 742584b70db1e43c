"""The result of one optimisation: a plain object handed from the trajectory to results, plots and CLI."""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Optional


@dataclass
class PhaseSummary:
    name: str
    t_start: float          # s
    t_end: float            # s
    m_start: float          # kg
    m_end: float            # kg


@dataclass
class Solution:
    mission: str
    converged: bool
    final_mass: float                   # kg
    final_time: float                   # s
    nlp_iterations: int
    wall_time: float                    # s, whole solve including mesh sequencing
    message: str = ""                   # optimizer's status text
    phases: list = field(default_factory=list)         # [PhaseSummary]
    terminal: dict = field(default_factory=dict)       # altitude_km, a_km, e, i_deg, raan_deg, argp_deg
    simulate_terminal_error: dict = field(default_factory=dict)  # position_m, velocity_m_s, mass_kg, ...
    # Timeseries at every node, phases concatenated. Keys at least: time (s), phase (str), r (m, (n,3)),
    # v (m/s), m (kg), u, w (1/s), h (m), mach, alpha (rad), q (Pa), thrust (N), v_rel (m/s, (n,3)).
    timeseries: dict = field(default_factory=dict)
    # Filled when not converged: {"verdict": "insufficient performance" | "not converged",
    #  "max_violation": float, "worst_constraint": str, "details": [...]}
    infeasibility: Optional[dict] = None
    extra: dict = field(default_factory=dict)          # anything else worth keeping (grid history, ...)
    # Live objects the figures of a fidelity-ladder run are drawn from (adaptive.run_ladder); not written
    # to summary.json. None for a single solve.
    figure_data: Optional[dict] = None
