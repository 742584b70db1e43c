"""The ladder's levels (seed Sec. V): the mission at one level (`level_mission`) and its problem
(`build_level_problem`), which levels run (`select_levels`), and how each is solved: its grid and IPOPT
options (`ladder_plan`, `INTERMEDIATE_IPOPT`, `INTERMEDIATE_SEGMENTS`, `LEVEL_MU_INIT`)."""
from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np

from .. import blas as _blas
from .. import trajectory as T

def level_mission(mission, level):
    """The mission at one `mission.FidelityLevel`: its physics, and constraints.max_q_alpha and
    constraints.stability only when the level asks for them (the other constraints unchanged)."""
    phys = dataclasses.replace(mission.physics, gravity=level.gravity, atmosphere=level.atmosphere,
                               wind=level.wind, thrust_at_altitude=level.thrust_at_altitude, aero=level.aero)
    cons = dataclasses.replace(mission.constraints,
                               max_q_alpha=mission.constraints.max_q_alpha if level.q_alpha else None,
                               stability=list(mission.constraints.stability) if level.stability else [])
    return dataclasses.replace(mission, physics=phys, constraints=cons)


def build_level_problem(mission, *, num_segments=None, aero_factory=None, wind=None, guess=None, name=None):
    """A set-up problem of `trajectory.build_problem` with ``wind`` (a WindProfile, e.g. the Kriging wind
    surfaces) in place of the mission's table profile, holding ``guess`` (a Solution: warm start) or the
    automatic guess."""
    prob = T.build_problem(mission, num_segments=num_segments, setup=True, name=name,
                           aero_factory=aero_factory, wind=wind if mission.physics.wind else None)
    T.set_initial_guess(prob, mission, guess)
    return prob


def _phases_before_setup(prob):
    """The Dymos phases of a problem built with setup=False (static subsystems: not set up yet)."""
    info = prob.model._static_subsystems_allprocs.get(T.TRAJ)
    if info is None:
        raise RuntimeError("build_level_problem: no trajectory in the problem")
    return list(info.system._phases.values())


def stability_applied(prob):
    """Whether the set-up problem holds a `StabilityComp` (the W <= 1 constraint of seed eq. 4)."""
    from ..components.stability import StabilityComp
    return any(isinstance(s, StabilityComp) for s in prob.model.system_iter(recurse=True))

def select_levels(mission, levels=None):
    """The ladder levels to run: all (None), or a list of 1-based indices or names."""
    ladder = list(mission.ladder)
    if not ladder:
        raise ValueError("the mission defines no [[ladder]] levels")
    if levels is None:
        return ladder
    out = []
    for key in levels:
        if isinstance(key, (int, np.integer)) and not isinstance(key, bool):
            if not 1 <= key <= len(ladder):
                raise ValueError(f"level {key} out of range 1..{len(ladder)}")
            out.append(ladder[key - 1])
        else:
            match = [lv for lv in ladder if lv.name == str(key)]
            if not match:
                raise ValueError(f"no ladder level {key!r}; levels are {[lv.name for lv in ladder]}")
            out.append(match[0])
    return out


def blas_threads(n=1):
    """Context manager limiting the BLAS threads (`mdo_ascent.blas.threads`). The Kriging
    predictor's many small triangular solves ran 8x slower with OpenBLAS threads on 2 loaded cores."""
    return _blas.threads(n)


def same_nlp(a, b):
    """Whether two `mission.FidelityLevel` define the same NLP (physics, constraints and grid; the name and
    the adaptive flag aside): an adaptive level after such a level starts its EIF loop on that level's
    problem and optimum instead of re-solving it."""
    keys = ("gravity", "atmosphere", "wind", "thrust_at_altitude", "aero", "q_alpha", "stability",
            "num_segments")
    return all(getattr(a, k) == getattr(b, k) for k in keys)


def _level_segments(num_segments, k, level, mission):
    """Segments per phase of the k-th chosen level: ``num_segments`` (an int for every level, or one entry
    per chosen level, None entries falling through), else the level's own, else the mission grid's."""
    if num_segments is not None and not isinstance(num_segments, (int, np.integer)):
        seq = list(num_segments)
        n = seq[k] if k < len(seq) else None
    else:
        n = num_segments
    return int(n or level.num_segments or mission.grid.num_segments)


#: IPOPT options of the intermediate ladder levels (`run_ladder` ``intermediate_options``): their optima only
#: start the next, different NLP, so they stop at a loose "acceptable" point (objective change 1e-4
#: relative over 3 iterations, driver-scaled constraints 1e-3). Measured on the seed case (6 segments
#: per phase): levels 1-3 took 25 + 38 + 15 NLP iterations instead of 87 + 77 + 121 with the final masses
#: within 28, 0.6 and 0.5 kg of the tight ones, and level 4 needed 102 iterations from that guess
#: against 106 from the tight one.
INTERMEDIATE_IPOPT = {"acceptable_obj_change_tol": 1e-4, "acceptable_iter": 3, "acceptable_constr_viol_tol": 1e-3}

#: At most this many IPOPT iterations for a level whose optimum only starts a different NLP (an intermediate
#: level the next one does not continue: levels 1-3 of the seed ladder; `intermediate_settings`). On the seed
#: case they take 10-56 iterations each; one perturbed start's level 2 wandered for 197 (docs/method.md). A
#: level stopped by the cap is not converged, and the next level starts from the last converged optimum.
INTERMEDIATE_MAX_ITER = 80


def intermediate_settings(settings, options, plan):
    """Add ``options`` (`run_ladder`'s ``intermediate_options``) to a level's IPOPT ``settings`` when its plan is
    intermediate; a level whose answer only starts the next, different NLP (not continued by it, no EIF loop
    of its own) also stops after `INTERMEDIATE_MAX_ITER` iterations (or the mission's own ``max_iter`` if
    lower). No options (None, {}): the settings are left as they are."""
    if not options or not plan.intermediate or settings is None:
        return
    settings.update(options)
    if plan.final_intermediate and not plan.continued and not plan.coarse_loop and INTERMEDIATE_MAX_ITER:
        settings["max_iter"] = int(min(INTERMEDIATE_MAX_ITER, settings.get("max_iter") or INTERMEDIATE_MAX_ITER))


#: Segments per phase of the intermediate ladder levels (`run_ladder` ``intermediate_segments``): a coarse
#: grid for the levels whose optimum only starts the next, different NLP (mesh sequencing: the next level
#: interpolates the coarse optimum onto its own grid). Measured on the seed case with
#: `INTERMEDIATE_IPOPT`: levels 1-3 on 3 segments take 59-61 iterations and 2.9-5.0 s, on 6-10 segments
#: 72-78 iterations and 4.9-12.5 s. What level 4 needs after them is not predictable: 58-329 iterations
#: from the 3-segment optimum, 57-181 from the same-grid one, 91-212 cold (grids 5-10; docs/method.md).
INTERMEDIATE_SEGMENTS = 3

#: IPOPT's initial barrier parameter for a ladder level warm started from the previous level's optimum
#: (`run_ladder` ``level_mu_init``): that point is the optimum of another NLP (level 4 adds q*alpha and
#: W <= 1 and moves the optimum by ~1100 kg), not this one's, so IPOPT's own default 0.1 replaces
#: trajectory.WARM_MU_INIT (1e-6, for a guess near this NLP's optimum). Level 4 from the 3-segment level 3
#: on 5/6/7/8/10 segments: 95/131/127/126/83 iterations with 0.1, 71/172/99/107/300 (max_iter, not
#: converged) with 1e-6.
LEVEL_MU_INIT = 0.1


@dataclass
class LevelPlan:
    """How `run_ladder` solves one chosen level (`ladder_plan`)."""
    grid: int                   # segments per phase of the problem the level builds (or continues on)
    final_grid: int             # the level's own grid; > grid: after its EIF loop, one solve on this grid
    intermediate: bool          # the solves on ``grid`` only start another solve: ``intermediate_options``
    final_intermediate: bool    # the final solve (final_grid > grid) only starts the next level
    continued: bool             # the next (adaptive, `same_nlp`) level runs its EIF loop on this problem

    @property
    def coarse_loop(self):
        return self.final_grid > self.grid


def _check_segments(name, value):
    if value is None:
        return None
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < 0:
        raise ValueError(f"{name} must be a non-negative int (0: off), got {value!r}")
    return int(value)


def ladder_plan(mission, chosen, num_segments=None, *, reuse=True, intermediate_segments=None, loop_segments=None):
    """The grid and IPOPT options of each chosen level in `run_ladder` (a `LevelPlan` per level).

    Every level's own grid is `_level_segments`. Then, unless ``num_segments`` is a per-level sequence
    (taken as given):

    * an adaptive level runs its EIF loop on min(loop_segments, own grid) segments per phase
      (``loop_segments`` None: the mission's ``[adaptive] loop_segments``; 0: its own grid). On a coarser
      grid than its own (a *coarse loop*) the loop's solves only place the samples: they get the
      intermediate options, and one final solve on the level's own grid, warm started from the loop's
      last optimum with the final surfaces, gives the level's answer;
    * a level whose NLP the next, adaptive level shares (`same_nlp`, same own grid; ``reuse``) is
      *continued*: it is solved on the next level's loop grid and the EIF loop starts on its problem and
      optimum. It is intermediate when that loop is coarse;
    * every other level but the last only starts the next, different NLP: intermediate, and (if not
      adaptive) on min(intermediate_segments, its grid).
    """
    n_inter = _check_segments("intermediate_segments", intermediate_segments)
    lp = _check_segments("loop_segments", mission.adaptive.loop_segments if loop_segments is None else loop_segments)
    n = len(chosen)
    own = [_level_segments(num_segments, k, lv, mission) for k, lv in enumerate(chosen)]
    explicit = num_segments is not None and not isinstance(num_segments, (int, np.integer))
    loop = [min(lp, own[k]) if lv.adaptive and lp and not explicit else own[k] for k, lv in enumerate(chosen)]
    cont = [bool(reuse and k + 1 < n and chosen[k + 1].adaptive and same_nlp(lv, chosen[k + 1])
                 and own[k] == own[k + 1]) for k, lv in enumerate(chosen)]
    plans = []
    for k, lv in enumerate(chosen):
        last = k + 1 == n
        if cont[k]:                 # solved on the next level's loop grid; its final solve is the next one's
            grid = final = loop[k + 1]
            inter = loop[k + 1] < own[k + 1]
        else:
            grid, final = loop[k], own[k]
            inter = (lv.adaptive and loop[k] < own[k]) or not last
            if not last and not lv.adaptive and n_inter and not explicit and not (k > 0 and cont[k - 1]):
                grid = final = min(n_inter, grid)
        plans.append(LevelPlan(grid, final, bool(inter), not last, cont[k]))
    return plans


def level_grids(mission, chosen, num_segments=None, *, reuse=True, intermediate_segments=None, loop_segments=None):
    """Segments per phase of the problem each chosen level builds (or continues on) in `run_ladder`
    (`ladder_plan` ``grid``: an adaptive level with a coarse EIF loop ends with one more solve on its own
    grid, ``final_grid``)."""
    return [p.grid for p in ladder_plan(mission, chosen, num_segments, reuse=reuse,
                                        intermediate_segments=intermediate_segments, loop_segments=loop_segments)]


#: Iteration cap of the probe of `run_ladder` ``drop_levels`` (`probe_level`): the top level solved first
#: from the ladder's starting guess; converged within this many IPOPT iterations, the levels below it are
#: not needed. Measured (docs/method.md, ladder section): seed case, level 4 from the automatic guess on the
#: 6-segment loop grid with the intermediate exit, 40-59 iterations from 7 of 8 perturbed starts and 500
#: (max_iter) from the eighth, where the ladder's warm level 4 took 26; levels 1-3 take 3-7 s, about as long
#: as 100 iterations of that problem, so a probe unconverged by then has cost what the levels below it cost.
#: 200 until 24 Dec 2026.
PROBE_MAX_ITER = 100


def probe_level(chosen, plan):
    """Index of the level `run_ladder` probes for ``drop_levels`` (0: none): the last chosen level, or the
    one before it when the last (adaptive) level continues on its problem (`LevelPlan.continued`: level 4
    of the seed ladder, whose NLP is level 5's). The levels below it can be skipped only when none of them
    is adaptive (their samples would be lost)."""
    n = len(chosen)
    top = n - 2 if n >= 2 and plan[n - 2].continued else n - 1
    if top <= 0 or any(lv.adaptive for lv in chosen[:top]):
        return 0
    return top


#: EIF samples per cheaper level (`run_ladder` ``presample``), taken on its optimum without a re-solve and
#: counted against the adaptive level's budget. Off: on the seed case (every level run, 2 per level, one
#: perturbed guess) 404 iterations instead of 487 but a final mass 5.1 kg above the truth instead of 1.1
#: below: levels 1-3 fly where level 5 does not (no q*alpha limit), and their samples are lost to level 5.
PRESAMPLE = 0
