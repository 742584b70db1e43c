"""Surrogates of a mission (seed Sec. VI.A-B): the expensive aero data source (`aero_source`), the initial
`AeroSurrogate` on a seeded Latin hypercube (`initial_surrogate`), the wind model (`wind_model`) and the
``aero_factory`` of `trajectory.build_problem` on the surrogate (`kriging_aero_factory`)."""
from __future__ import annotations

import dataclasses
import os
import tempfile
import time as _time

from .. import forked, trajectory as T
from ..components.wind import TableWindProfile, representative_profile
from ..surrogates import AeroSurrogate, AnalyticAeroSource, KrigingAeroComp, KrigingWindProfile, TableAeroSource
from ..surrogates import user_sources as U

#: Sub-folder of a ladder's checkpoint folder holding a command source's run folders.
AERO_RUNS = "aero_runs"

COEFFICIENTS = ("CD", "CL")

def aero_source(mission, *, allow_code=False, run_root=None, workers=None):
    """The expensive aero data source of ``mission.surrogates.aero`` (counts its evaluations).

    A ``python`` or ``command`` source runs code the mission file names: it is refused
    (`user_sources.CodeNotAllowed`, one line) unless ``allow_code`` or the mission file's folder is
    trusted (``MDO_ASCENT_TRUSTED_DIRS``). ``run_root``: the folder of a command source's run folders
    (default a new temporary folder; `run_ladder` puts them in its checkpoint folder). ``workers``:
    concurrent samples (default ``[adaptive] workers``)."""
    opt = mission.surrogates.aero
    if opt.source == "analytic":
        return AnalyticAeroSource()
    if opt.source == "file":
        return TableAeroSource(opt.file)
    if opt.source in U.CODE_SOURCES:
        src_file = getattr(mission, "source", None)
        base = os.path.dirname(os.path.abspath(src_file)) if src_file else None
        nw = int(workers if workers is not None else getattr(mission.adaptive, "workers", 1))
        if opt.source == "python":
            U.check_code_allowed("python", opt.function, src_file, allow_code)
            try:
                return U.PythonAeroSource(opt.function, search_dir=base, workers=nw)
            except ValueError as exc:
                raise U.CodeNotAllowed(f"{src_file or 'mission'}: surrogates.aero.function = {opt.function!r}: "
                                       f"{' '.join(str(exc).split())}") from None
        U.check_code_allowed("command", " ".join(opt.command), src_file, allow_code)
        if run_root is None:
            run_root = tempfile.mkdtemp(prefix="mdo_ascent_aero_runs_")
        return U.CommandAeroSource(opt.command, run_root, timeout_s=opt.timeout_s, workers=nw, base_dir=base)
    raise ValueError(f"surrogates.aero.source must be one of 'analytic', 'file', 'python', 'command', "
                     f"got {opt.source!r}")


def aero_runs_dir(checkpoint):
    """Where `run_ladder` puts a command source's run folders: ``<checkpoint>/aero_runs/run-<UTC time>-<pid>``
    (a resumed run adds its own, the earlier runs' folders are kept)."""
    stamp = _time.strftime("%Y%m%dT%H%M%SZ", _time.gmtime())
    return os.path.join(os.fspath(checkpoint), AERO_RUNS, f"run-{stamp}-{os.getpid()}")


def aero_bounds(mission):
    """The sample box ((M_lo, M_hi), (alpha_lo, alpha_hi)) of ``[surrogates.aero]`` (alpha in rad)."""
    o = mission.surrogates.aero
    return ((o.mach_min, o.mach_max), (o.alpha_min, o.alpha_max))


def initial_surrogate(mission, source=None, *, n=None, seed=None, tune=None, **kwargs):
    """The initial `AeroSurrogate`: ``n`` (default ``initial_samples``) seeded LHS points of ``source``
    (default `aero_source`) over the mission's sample box; a 'file' source uses its tabulated points.

    ``tune`` (default ``[surrogates.aero] tune``) chooses the kernels by the max |SCVR|; without tuning
    the ``poly``/``corr`` of the mission are used. Extra keyword arguments go to `AeroSurrogate`."""
    o = mission.surrogates.aero
    source = source if source is not None else aero_source(mission)
    tune = o.tune if tune is None else bool(tune)
    kw = dict(bounds=aero_bounds(mission), tune=tune, poly=o.poly, corr=o.corr,
              seed=o.seed if seed is None else seed)
    kw.update(kwargs)
    if isinstance(source, TableAeroSource):
        x = source.points()
        cd, cl = source.evaluate(x[:, 0], x[:, 1])
        return AeroSurrogate(x[:, 0], x[:, 1], cd, cl, **kw)
    return AeroSurrogate.from_source(source, n=o.initial_samples if n is None else int(n), **kw)


def kriging_aero_factory(surrogate):
    """``aero_factory(num_nodes)`` for `trajectory.build_problem`: a `KrigingAeroComp` on the shared,
    in-place retrainable ``surrogate``."""
    def factory(num_nodes):
        return KrigingAeroComp(num_nodes=num_nodes, surrogate=surrogate)
    factory.surrogate = surrogate
    return factory


def wind_model(mission, tune=None):
    """The wind profile of a mission with wind: `KrigingWindProfile` of the sounding (``[wind] file`` or
    the shipped one) when ``[surrogates.wind] model = "kriging"`` (seed Sec. VI.B), else the spline table
    (`trajectory.wind_profile`)."""
    o = mission.surrogates.wind
    tune = o.tune if tune is None else bool(tune)
    conv = mission.wind.direction_convention
    if o.model == "table":
        return T.wind_profile(dataclasses.replace(mission, physics=dataclasses.replace(mission.physics,
                                                                                        wind=True)))
    return KrigingWindProfile.of_table(_sounding(mission), convention=conv, tune=tune)


def _sounding(mission):
    """The sounding a Kriging wind model fits: ``[wind] file`` or the shipped one, a `TableWindProfile`."""
    conv = mission.wind.direction_convention
    return TableWindProfile.from_csv(mission.wind.file, convention=conv) if mission.wind.file \
        else representative_profile(convention=conv)


def start_wind_model(mission):
    """`wind_model` of the mission started beside the caller: a job whose ``result()`` is (the model, the seconds
    its fit took) and ``close()`` stops it, ``forked`` whether a child was started. A tuned Kriging profile's two
    SCVR tunings (speed, direction) run in a forked child each (`KrigingWindProfile.start`: four processes with
    the aero surfaces' two fill both cores more evenly than three), any other model's fit in one child."""
    o = mission.surrogates.wind
    if o.model == "table" or not o.tune:
        return forked.start(_timed, wind_model, mission)
    return _WithSeconds(KrigingWindProfile.start(_sounding(mission), convention=mission.wind.direction_convention,
                                                 tune=True))


def _timed(fn, *args):
    """(fn(*args), seconds it took)."""
    t0 = _time.perf_counter()
    return fn(*args), _time.perf_counter() - t0


class _WithSeconds:
    """A `surrogates.wind.StartedWindProfile` whose ``result()`` is (the profile, its fit's seconds); ``profile``: the
    object `result` fills and returns."""

    def __init__(self, job):
        self.job, self.forked, self.profile = job, job.forked, job.profile

    def result(self):
        return self.job.result(), self.job.seconds

    def close(self):
        self.job.close()
