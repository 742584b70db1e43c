"""The user's own aerodynamic analysis as an expensive data source (issue #14): a Python function or an
external program (a CFD code) per sample.

* `PythonAeroSource(spec)`: ``spec = "package.module:callable"``, ``callable(mach, alpha_rad[, re]) ->
  (CD, CL)`` on 1-D arrays; ``re`` (Re', the unit Reynolds number in 1/m) is passed when the callable
  takes a third positional argument (`accepts_re`). The module is imported with the mission file's folder first on ``sys.path``
  (a ``my_aero.py`` next to the mission is found). ``workers > 1``: the points of one call are split
  over a process pool (the callable must then be importable by name, which ``spec`` guarantees).
* `CommandAeroSource(command, run_root)`: one run of an external program per sample. ``command`` is an
  argument list, run WITHOUT a shell (``subprocess.run(list, shell=False)``). Placeholders are
  substituted only as WHOLE arguments: an argument that is exactly ``{mach}``, ``{alpha_deg}``, ``{re}``,
  ``{run_dir}`` or ``{python}`` (the running interpreter) is replaced by the value (``repr`` of the
  float, the absolute run folder, ``sys.executable``); every other argument is passed verbatim (a
  placeholder inside a longer argument, ``--mach={mach}``, is refused when the mission is read, so a
  value can never be spliced into a larger string). The program runs with its working directory set to
  its own fresh run folder ``run_root/sample_NNNNN`` (``..._retry`` for the second attempt), the only
  place it is told to write; its stdout and stderr go to ``stdout.txt`` / ``stderr.txt`` there.
  ``{re}`` in the command makes the source ask for Re' (``uses_re``).

  Result file (decision): the program writes ``aero_result.json`` in its run folder, a JSON object
  with the two numbers ``{"CD": 0.31, "CL": 0.12}`` (other keys are ignored). A run fails when the
  program exits non-zero, exceeds ``timeout_s`` (it is killed), or leaves no readable result with two
  finite numbers. A failed run is retried once in a new folder; a second failure raises
  `AeroSampleError` (one line naming the sample and its folder) carrying every sample of the call that
  did complete (``completed``), so the ladder's checkpoint keeps them (``mdo-ascent run --resume``).
  ``workers > 1``: that many runs at once (each is its own process; a thread pool waits on them).

Under MPI (decision): a run launched as ``mpiexec -n N python -m mpi4py.futures -m mdo_ascent run ...``
(rank 0 runs the program, the N - 1 other ranks wait as mpi4py's shared pool of workers) spreads every
multi-point call of both sources over those N - 1 ranks through ``mpi4py.futures.MPIPoolExecutor``
(`mpi_pool`): a command source's runs one per task (retry included, in the worker's rank; the run folders
must be on a file system the ranks share), a python source's points in N - 1 chunks. The launch decides
the concurrency there, ``workers`` is not used. Under a plain ``mpiexec -n N`` with N > 1 every rank would
run the whole program: a multi-point call is refused then (`MPI_LAUNCH`), one line saying how to launch.

Re' (decision): the surrogate is a function of (M, alpha) only, so Re' is a condition of each sample, not
a dimension of the fit. An adaptive sample is taken at a point of the optimal path: its Re' is that of the
flight there, rho V / mu(T) from the path's density, pressure and airspeed (`unit_reynolds`: T = p /
(rho R_air), Sutherland's viscosity; 0 in vacuum), passed by `adaptive.adaptive_sampling`. Where no flight
condition exists (the initial Latin hypercube, a table point) Re' is not available: the callable gets NaN
at those points and ``{re}`` is the argument ``nan``; the user's code chooses its own value there.

Running code named in a mission file is the user's explicit choice (mission files are shared):
`check_code_allowed` refuses a ``python`` / ``command`` source unless the run allows it
(``allow_code=True``: ``mdo-ascent run --allow-code``), or the mission file lies in a folder listed in the
environment variable ``MDO_ASCENT_TRUSTED_DIRS`` (``os.pathsep``-separated).
"""
from __future__ import annotations

import concurrent.futures as cf
import importlib
import json
import math
import os
import subprocess
import sys
from pathlib import Path

import numpy as np

from mdo_ascent import constants as C
from mdo_ascent.mpi_env import mpi_launch
from mdo_ascent.surrogates.aero_data import AeroDataSource

#: Placeholders of a command source's arguments (whole arguments only).
PLACEHOLDERS = ("{mach}", "{alpha_deg}", "{re}", "{run_dir}", "{python}")
#: The file a command writes in its run folder.
RESULT_FILE = "aero_result.json"
#: Environment variable: folders whose mission files may name code without --allow-code.
TRUSTED_DIRS_ENV = "MDO_ASCENT_TRUSTED_DIRS"
CODE_SOURCES = ("python", "command")
DEFAULT_TIMEOUT_S = 3600.0
#: Attempts per sample of a command source (one retry).
ATTEMPTS = 2


#: Sutherland's law for air, mu = MU_REF (T / T_REF)^1.5 (T_REF + S) / (T + S) (Pa s, K, K).
SUTHERLAND_MU_REF, SUTHERLAND_T_REF, SUTHERLAND_S = 1.716e-5, 273.15, 110.4


def unit_reynolds(rho, p, airspeed, r_gas=C.R_AIR):
    """Re' = rho |V| / mu(T) in 1/m, T = p / (rho r_gas), mu by Sutherland's law; 0 where rho <= 0."""
    rho, p, v = (np.asarray(a, dtype=float) for a in (rho, p, airspeed))
    out = np.zeros(np.broadcast(rho, p, v).shape)
    ok = np.broadcast_to(rho > 0.0, out.shape) & np.broadcast_to(p > 0.0, out.shape)
    rho, p, v = (np.broadcast_to(a, out.shape)[ok] for a in (rho, p, v))
    t = p / (rho * r_gas)
    mu = SUTHERLAND_MU_REF * (t / SUTHERLAND_T_REF) ** 1.5 * (SUTHERLAND_T_REF + SUTHERLAND_S) / (t + SUTHERLAND_S)
    out[ok] = rho * np.abs(v) / mu
    return out


def accepts_re(fn):
    """Whether ``fn`` takes a third positional argument (Re'): a third positional parameter or ``*args``.
    A callable without an inspectable signature is called with two."""
    import inspect
    try:
        params = list(inspect.signature(fn).parameters.values())
    except (TypeError, ValueError):
        return False
    pos = [q for q in params if q.kind in (q.POSITIONAL_ONLY, q.POSITIONAL_OR_KEYWORD)]
    return len(pos) >= 3 or any(q.kind == q.VAR_POSITIONAL for q in params)


def _re_optional(fn):
    """Whether ``fn``'s third positional parameter has a default (it may be called with two)."""
    import inspect
    try:
        params = [q for q in inspect.signature(fn).parameters.values()
                  if q.kind in (q.POSITIONAL_ONLY, q.POSITIONAL_OR_KEYWORD, q.VAR_POSITIONAL)]
    except (TypeError, ValueError):
        return True
    return len(params) < 3 or params[2].kind == params[2].VAR_POSITIONAL or params[2].default is not params[2].empty


def _re_or_nan(re, n):
    """The Re' array of n points, NaN where it is not available (module docstring)."""
    return np.full(n, np.nan) if re is None else np.asarray(re, dtype=float)


class CodeNotAllowed(ValueError):
    """A mission names code to run and the run did not allow it (one line)."""


class AeroSampleError(RuntimeError):
    """An expensive sample failed (after its retry). ``completed``: (mach, alpha rad, CD, CL) arrays of the
    samples of the same call that did complete (kept by the checkpoint)."""

    def __init__(self, message, completed=None):
        super().__init__(message)
        self.completed = completed if completed is not None else tuple(np.zeros(0) for _ in range(4))


def trusted_dirs(env=None):
    env = os.environ if env is None else env
    return [Path(p).resolve() for p in env.get(TRUSTED_DIRS_ENV, "").split(os.pathsep) if p.strip()]


def check_code_allowed(kind, what, mission_file, allow_code=False, env=None):
    """Raise `CodeNotAllowed` (one line) unless running the code ``what`` named by ``mission_file`` (a
    ``kind`` = "python" / "command" source) is allowed: ``allow_code`` or a trusted folder."""
    if allow_code:
        return
    if mission_file:
        here = Path(mission_file).resolve().parent
        for d in trusted_dirs(env):
            if here == d or d in here.parents:
                return
    where = f"{mission_file}: " if mission_file else "mission: "
    raise CodeNotAllowed(f"{where}surrogates.aero.source = {kind!r} runs code named in the mission file "
                         f"({what}); refused: run with --allow-code if you trust this file, or list its "
                         f"folder in {TRUSTED_DIRS_ENV}")


# --------------------------------------------------------------------------------------------------
# Python function
# --------------------------------------------------------------------------------------------------

def parse_function_spec(spec):
    """'package.module:callable' -> (module, attribute path); ValueError otherwise."""
    if not isinstance(spec, str) or spec.count(":") != 1:
        raise ValueError(f"expected 'package.module:callable', got {spec!r}")
    mod, attr = spec.split(":")
    ok = all(p.isidentifier() for p in mod.split(".")) and all(p.isidentifier() for p in attr.split("."))
    if not (mod and attr and ok):
        raise ValueError(f"expected 'package.module:callable' (dotted identifiers), got {spec!r}")
    return mod, attr


def load_function(spec, search_dir=None):
    """Import the callable named by ``spec``, with ``search_dir`` (the mission's folder) first on sys.path."""
    mod_name, attr = parse_function_spec(spec)
    added = False
    if search_dir is not None and str(search_dir) not in sys.path:
        sys.path.insert(0, str(search_dir))
        added = True
    try:
        obj = importlib.import_module(mod_name)
    except ImportError as exc:
        raise ValueError(f"cannot import {mod_name!r} for {spec!r}: {exc}") from None
    finally:
        if added:
            try:
                sys.path.remove(str(search_dir))
            except ValueError:        # pragma: no cover
                pass
    for part in attr.split("."):
        if not hasattr(obj, part):
            raise ValueError(f"{spec!r}: module {mod_name!r} has no {attr!r}")
        obj = getattr(obj, part)
    if not callable(obj):
        raise ValueError(f"{spec!r} is not callable")
    return obj


#: How a run spreads its aero samples over MPI ranks (`mpi_pool`).
MPI_LAUNCH = ("aero samples under MPI: launch with `mpiexec -n N python -m mpi4py.futures -m mdo_ascent run ...` "
              "(rank 0 runs the ladder, the N - 1 others evaluate the samples); under a plain `mpiexec -n N` "
              "every rank would run its own copy of the whole run")


def mpi_pool():
    """The worker ranks' executor when this process is rank 0 of a ``python -m mpi4py.futures`` launch with
    more than one rank: an ``mpi4py.futures.MPIPoolExecutor`` on its shared pool (module docstring), else
    None (not under MPI, or one rank: the local paths apply). RuntimeError (`MPI_LAUNCH`) under a plain
    multi-rank ``mpiexec``."""
    how = mpi_launch()
    if how is None:
        return None
    if how == "plain":
        raise RuntimeError(MPI_LAUNCH)
    from mpi4py.futures import MPIPoolExecutor
    return MPIPoolExecutor()


def _pool_or_local(workers, n, local):
    """(executor, concurrency) of a call of ``n`` points: the MPI pool (`mpi_pool`) or ``local(k)``, a local
    executor of k = min(workers, n) workers; (None, 1) for a serial call."""
    if n < 2:
        return None, 1
    pool = mpi_pool()
    if pool is not None:
        return pool, max(1, min(pool.num_workers, n))
    if workers < 2:
        return None, 1
    k = min(workers, n)
    return local(k), k


def _call_chunk(spec, search_dir, mach, alpha, re):
    """Worker of `PythonAeroSource` with workers > 1 (module level: picklable)."""
    fn = load_function(spec, search_dir)
    out = fn(mach, alpha) if re is None else fn(mach, alpha, re)
    return _as_pair(out, mach.size, spec)


def _as_pair(out, n, what):
    try:
        cd, cl = out
    except (TypeError, ValueError):
        raise ValueError(f"{what}: expected a pair (CD, CL), got {type(out).__name__}") from None
    dt = complex if (np.iscomplexobj(cd) or np.iscomplexobj(cl)) else float     # complex step (aero = "source")
    cd = np.broadcast_to(np.asarray(cd, dtype=dt), (n,)).copy()
    cl = np.broadcast_to(np.asarray(cl, dtype=dt), (n,)).copy()
    return cd, cl


class PythonAeroSource(AeroDataSource):
    """The user's function ``spec = "package.module:callable"`` (module docstring). ``fn(mach, alpha)``
    gives the exact values: `adaptive.surrogate_quality` uses it as the truth, and ``aero = "source"``
    as the aero model."""

    def __init__(self, spec, *, search_dir=None, uses_re=None, workers=1):
        super().__init__()
        self.spec = spec
        self.search_dir = None if search_dir is None else str(search_dir)
        self.fn = load_function(spec, self.search_dir)
        self.uses_re = accepts_re(self.fn) if uses_re is None else bool(uses_re)
        self.workers = max(1, int(workers))

    @property
    def truth(self):
        """The function at (M, alpha) (CD, CL, not counted as samples), or None for a function whose Re'
        argument has no default: its values at (M, alpha) alone are not defined (no error report against
        it, no ``aero = "source"``)."""
        if self.uses_re and not _re_optional(self.fn):
            return None
        return self._truth

    def _truth(self, mach, alpha):
        mach, alpha = np.asarray(mach), np.asarray(alpha)
        return _as_pair(self.fn(mach.ravel(), alpha.ravel()), mach.size, self.spec)

    def _evaluate(self, mach, alpha, re):
        r = _re_or_nan(re, mach.size) if self.uses_re else None
        pool, k = _pool_or_local(self.workers, mach.size, lambda k: cf.ProcessPoolExecutor(max_workers=k))
        if pool is None:
            out = self.fn(mach, alpha) if r is None else self.fn(mach, alpha, r)
            return _as_pair(out, mach.size, self.spec)
        chunks = np.array_split(np.arange(mach.size), k)
        with pool:
            futs = [pool.submit(_call_chunk, self.spec, self.search_dir, mach[c], alpha[c],
                                None if r is None else r[c]) for c in chunks]
            parts = [f.result() for f in futs]
        return (np.concatenate([p[0] for p in parts]), np.concatenate([p[1] for p in parts]))


# --------------------------------------------------------------------------------------------------
# External program
# --------------------------------------------------------------------------------------------------

def check_command(command):
    """ValueError (text for the mission error) unless ``command`` is a non-empty list of strings whose
    placeholders are whole arguments of `PLACEHOLDERS`."""
    if not isinstance(command, (list, tuple)) or not command or not all(isinstance(a, str) for a in command):
        raise ValueError("a non-empty list of strings (the program and its arguments; no shell)")
    if not command[0].strip():
        raise ValueError("a program name as the first element")
    for a in command:
        if a in PLACEHOLDERS:
            continue
        if "{" in a or "}" in a:
            raise ValueError(f"placeholders as whole arguments only (one of {', '.join(PLACEHOLDERS)}); "
                             f"argument {a!r} is not one")


def resolve_command(command, base_dir):
    """The command with relative paths that name existing files in ``base_dir`` (the mission's folder)
    made absolute: the program runs in its run folder."""
    out = []
    for a in command:
        if a not in PLACEHOLDERS and base_dir is not None and not os.path.isabs(a):
            p = Path(base_dir) / a
            if (os.sep in a or "/" in a or p.suffix) and p.is_file():
                a = str(p.resolve())
        out.append(a)
    return out


def substitute(command, *, mach, alpha_deg, re, run_dir):
    """The argument list of one run: whole-argument placeholders replaced, nothing else touched."""
    values = {"{mach}": repr(float(mach)), "{alpha_deg}": repr(float(alpha_deg)),
              "{re}": "nan" if re is None else repr(float(re)), "{run_dir}": str(run_dir),
              "{python}": sys.executable}
    return [values.get(a, a) for a in command]


def read_result(run_dir):
    """(CD, CL) from ``run_dir/aero_result.json``; ValueError saying what is wrong."""
    f = Path(run_dir) / RESULT_FILE
    if not f.is_file():
        raise ValueError(f"no {RESULT_FILE} written")
    try:
        data = json.loads(f.read_text(encoding="utf-8"))
    except (ValueError, OSError) as exc:
        raise ValueError(f"{RESULT_FILE} is not JSON ({' '.join(str(exc).split())})") from None
    if not isinstance(data, dict) or "CD" not in data or "CL" not in data:
        raise ValueError(f'{RESULT_FILE} must be an object {{"CD": number, "CL": number}}')
    vals = []
    for k in ("CD", "CL"):
        v = data[k]
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
            raise ValueError(f"{RESULT_FILE}: {k} = {v!r} is not a finite number")
        vals.append(float(v))
    return tuple(vals)


def _tail(path, n=200):
    try:
        text = " ".join(Path(path).read_text(encoding="utf-8", errors="replace").split())
    except OSError:
        return ""
    return text[-n:]


def _folder(run_root, k, attempt):
    return Path(run_root) / (f"sample_{k:05d}" + ("" if attempt == 0 else f"_retry{attempt}"))


def run_sample(job, k, mach, alpha, re):
    """(CD, CL, program runs) of sample number k of a `CommandAeroSource` (``job``: its `_job`), or raise
    `AeroSampleError` after `ATTEMPTS` failures. Module level: a worker process or rank runs it."""
    why = ""
    for attempt in range(ATTEMPTS):
        run_dir = _folder(job["run_root"], k, attempt)
        run_dir.mkdir(parents=True, exist_ok=False)
        args = substitute(job["command"], mach=mach, alpha_deg=alpha / C.DEG, re=re, run_dir=run_dir.resolve())
        try:
            with open(run_dir / "stdout.txt", "wb") as out, open(run_dir / "stderr.txt", "wb") as err:
                proc = subprocess.run(args, shell=False, cwd=run_dir, stdout=out, stderr=err,
                                      stdin=subprocess.DEVNULL, timeout=job["timeout_s"], env=job["env"])
            if proc.returncode != 0:
                tail = _tail(run_dir / "stderr.txt")
                why = f"exit code {proc.returncode}" + (f" ({tail})" if tail else "")
                continue
            return read_result(run_dir) + (attempt + 1,)
        except subprocess.TimeoutExpired:
            why = f"no result within the timeout of {job['timeout_s']:g} s (killed)"
        except OSError as exc:
            why = f"cannot run {args[0]!r} ({exc.strerror or exc})"
        except ValueError as exc:
            why = str(exc)
    raise AeroSampleError(f"aero sample {k} (M {mach:.6g}, alpha {alpha / C.DEG:.6g} deg) failed "
                          f"{ATTEMPTS} times, last: {why}; run folder {run_dir}")


class CommandAeroSource(AeroDataSource):
    """One run of an external program per sample (module docstring)."""

    def __init__(self, command, run_root, *, timeout_s=DEFAULT_TIMEOUT_S, workers=1, uses_re=None,
                 base_dir=None, env=None):
        check_command(command)
        super().__init__()
        self.command = resolve_command(list(command), base_dir)
        uses_re = "{re}" in self.command if uses_re is None else uses_re
        self.run_root = Path(run_root)
        self.timeout_s = float(timeout_s)
        self.workers = max(1, int(workers))
        self.uses_re = bool(uses_re)
        self.env = env
        self.n_runs = 0            # program runs, retries included
        self._next = 0

    def _job(self):
        """What a run of one sample needs (picklable: a worker rank under MPI runs `run_sample` on it)."""
        return {"command": self.command, "run_root": str(self.run_root), "timeout_s": self.timeout_s,
                "env": self.env}

    def _evaluate(self, mach, alpha, re):
        n = mach.size
        ks = [self._next + i + 1 for i in range(n)]
        self._next += n
        cd, cl = np.full(n, np.nan), np.full(n, np.nan)
        errors = []
        rr = [None if re is None else float(re[i]) for i in range(n)]       # None: {re} is nan
        tasks = [(self._job(), ks[i], float(mach[i]), float(alpha[i]), rr[i]) for i in range(n)]

        def take(i, call):
            try:
                cd[i], cl[i], runs = call()
                self.n_runs += runs
            except AeroSampleError as exc:
                self.n_runs += ATTEMPTS
                errors.append((i, exc))

        pool, _ = _pool_or_local(self.workers, n, lambda k: cf.ThreadPoolExecutor(max_workers=k))
        if pool is None:
            for i in range(n):
                take(i, lambda: run_sample(*tasks[i]))
                if errors:
                    break
        else:                       # a local thread pool, or one task per sample on the MPI worker ranks
            with pool:
                futs = [pool.submit(run_sample, *t) for t in tasks]
                for i, f in enumerate(futs):
                    take(i, f.result)
        if errors:
            done = np.isfinite(cd) & np.isfinite(cl)
            i, exc = min(errors, key=lambda e: e[0])
            done_log = (mach[done], alpha[done], cd[done], cl[done])
            if np.any(done):          # the completed runs are paid for: log them as samples
                self.n_evaluations += int(np.count_nonzero(done))
                self.log.append({"mach": done_log[0], "alpha": done_log[1], "re": None,
                                 "CD": done_log[2], "CL": done_log[3], "partial": True})
            more = f" ({len(errors) - 1} other sample(s) of the batch failed too)" if len(errors) > 1 else ""
            raise AeroSampleError(str(exc) + more, completed=done_log)
        return cd, cl
