"""What `run_ladder` returns: a `LevelResult` per level it solved, a `SkippedLevel` per level it did not run, and
the `LadderResult` holding them (with the surrogates, the source and the wind); ``record()`` gives each level's
JSON-ready entry of summary.json ``levels``."""
from __future__ import annotations

from dataclasses import dataclass, field

from .eif_path import EIFPath


@dataclass
class LevelResult:
    level: object                       # mission.FidelityLevel
    solution: object                    # Solution
    n_aero_samples: int
    guess: str                          # "automatic" | "warm: <level name>"
    stability_requested: bool
    stability_applied: bool
    eif_history: list = field(default_factory=list)     # [EIFIteration] (adaptive levels)
    initial_eif: EIFPath = field(default=None, repr=False)   # EIF of the optimum on the initial surfaces
    setup_time_s: float = 0.0
    nlp_iterations_total: int = 0
    wall_time_s: float = 0.0
    num_segments: int = 0               # segments per phase of the level's grid
    loop_segments: int = 0              # of its EIF loop, when coarser (`LevelPlan.coarse_loop`); else 0
    probe: dict = None                  # a failed probe of this level (`probe_level`), counted in its totals

    def record(self):
        sol = self.solution
        lv = self.level
        out = {"name": lv.name, "final_mass_kg": sol.final_mass, "converged": sol.converged,
               "nlp_iterations": self.nlp_iterations_total, "wall_time_s": self.wall_time_s,
               "n_aero_samples": self.n_aero_samples, "guess": self.guess, "num_segments": self.num_segments,
               "physics": {"gravity": lv.gravity, "atmosphere": lv.atmosphere, "wind": lv.wind,
                           "thrust_at_altitude": lv.thrust_at_altitude, "aero": lv.aero},
               "q_alpha": lv.q_alpha, "stability_requested": self.stability_requested,
               "stability_applied": self.stability_applied, "adaptive": lv.adaptive,
               "final_time_s": sol.final_time, "message": sol.message}
        if self.loop_segments:
            out["loop_segments"] = self.loop_segments
        if self.probe:
            out["probe"] = dict(self.probe)
        if self.stability_requested and not self.stability_applied:
            out["note"] = "stability constraint W <= 1 requested but not in the trajectory yet; q*alpha only"
        return out


@dataclass
class SkippedLevel:
    """A level `run_ladder` did not run (``drop_levels``): the level and why."""
    level: object                       # mission.FidelityLevel
    why: str

    def record(self):
        return {"name": self.level.name, "skipped": True, "why": self.why, "note": f"skipped: {self.why}",
                "converged": None, "final_mass_kg": None, "nlp_iterations": 0, "wall_time_s": 0.0,
                "n_aero_samples": 0, "adaptive": self.level.adaptive}


@dataclass
class LadderResult:
    levels: list                        # [LevelResult]
    surrogate: object                   # AeroSurrogate, after adaptive sampling
    initial_surrogate: object           # a copy of the surrogate before any adaptive sample
    source: object
    wind: object                        # WindProfile used by the wind levels (or None)
    wall_time_s: float = 0.0
    mission: object = None              # the mission (for the atmosphere figure)
    truth: object = None                # exact aero functions (analytic source) for the surface figures
    skipped: list = field(default_factory=list)     # [SkippedLevel] (``drop_levels``), in ladder order

    @property
    def solution(self):
        """The last level's Solution, with extra['levels'] and extra['eif_history']."""
        return self.levels[-1].solution

    @property
    def eif_history(self):
        return [it for lv in self.levels for it in lv.eif_history]
