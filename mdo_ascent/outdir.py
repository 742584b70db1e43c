"""Where results go, and what may be replaced there: nothing of the user's is ever deleted or lost.

`results.write_results` replaces its output directory ``DIR`` as a whole. Before it does, and before the
command starts a solve, `check_out_dir` makes sure that ``DIR`` can be written and that replacing it loses
nothing but an earlier result of this tool:

* ``DIR`` must be absent, an empty directory, or a result of this tool: it holds the marker file
  ``.mdo-ascent-result`` (JSON: tool, version, kind, mission, mission file, time, pid and the list of the
  files written) and nothing that the marker does not list, or (results written before the marker existed)
  it has the old layout: a ``summary.json`` with ``mdo_ascent_version`` and nothing but ``timeseries.csv``,
  ``n2.html``, ``aero_samples.csv`` and the figures its ``files`` lists (any ``plots/*.png`` without a list). A ``launch_window/`` folder of the launch-window
  command inside ``DIR`` is moved into the new result, never deleted.
* Anything else (a file, a folder below a file, a folder that cannot be written, a folder holding other
  files, the folder of the mission file, the current folder or one containing it) is refused with a
  one-line `OutDirError`.

Temporary names carry the writer's pid: ``.DIR.tmp-<pid>-<token>`` (the new result being written) and
``.DIR.old-<pid>-<token>`` (the previous result, aside for the instant between the two renames of the
swap). `recover` (run by `check_out_dir`) removes the temporary folders of runs whose process is gone and,
when ``DIR`` is missing but an ``.DIR.old-*`` of a dead run exists (a kill between the two renames), renames
it back to ``DIR``. Folders of a live process are never touched.

The launch-window command writes into its folder as it goes (never replacing it): `check_launch_window_out`
accepts an absent or empty folder or one holding only launch-window files.
"""
from __future__ import annotations

import json
import os
import re
import shutil
import signal
import tempfile
import time
import uuid
from contextlib import contextmanager
from pathlib import Path

MARKER = ".mdo-ascent-result"
RUN, LAUNCH_WINDOW = "run", "launch-window"
LAUNCH_WINDOW_SUBDIR = "launch_window"
PROGRESS_FILES = ("ladder_progress.json", "aero_samples.csv")     # checkpoint.PROGRESS, AERO_SAMPLES
#: A command aero source's run folders inside DIR.progress (adaptive.AERO_RUNS): kept, never removed.
PROGRESS_RUNS = "aero_runs"

#: Top-level entries of a result written without a marker (results.py layout; report.html since issue #13,
#: recognised so that a result whose marker was lost is still one).
LEGACY_RUN_FILES = ("summary.json", "timeseries.csv", "plots", "n2.html", "aero_samples.csv", "report.html")
#: What the launch-window command writes (launch_window.py TABLE, SOUNDINGS_SUBDIR, PLANNING_FILE).
_LAUNCH_WINDOW_FILE = re.compile(r"^(launch_window\.(csv|json|png)|planning\.npz|\.planning\.npz\.fingerprint"
                                 r"|soundings/[^/]+\.(json|npz)|(soundings/)?\.[^/]+\.tmp-[^/]+|\.mdo-ascent-result)$")
#: ``.NAME.tmp-<pid>-<token>`` / ``.NAME.old-<pid>-<token>`` next to a results directory.
_LEFTOVER = re.compile(r"^\.(?P<name>.+)\.(?P<kind>tmp|old)-(?P<pid>\d+)-(?P<token>[0-9a-f]{8})$")
#: A temporary file of checkpoint._replace inside DIR.progress.
_PROGRESS_TMP = re.compile(r"^\.(ladder_progress\.json|aero_samples\.csv)\.tmp-[0-9a-f]+$")

_SHOW = 3           # foreign entries named in a refusal


class OutDirError(OSError):
    """The output location cannot be used; the message is one line."""


class NotAFolderError(OutDirError, NotADirectoryError):
    """The output path (or a parent) is a file."""


# --- the marker ------------------------------------------------------------------------------------

def write_marker(directory, kind, *, mission_name=None, mission_file=None, files=None):
    """Write the marker into ``directory``; ``files``: the relative paths written (default: all files)."""
    from . import __version__
    d = Path(directory)
    if files is None:
        files = _files(d)
    doc = {"tool": "mdo_ascent", "version": __version__, "kind": kind,
           "mission": mission_name, "mission_file": None if mission_file is None else str(mission_file),
           "written": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()), "pid": os.getpid(),
           "token": uuid.uuid4().hex,
           "files": [f for f in files if f != MARKER]}
    (d / MARKER).write_text(json.dumps(doc, indent=1) + "\n", encoding="utf-8")
    return d / MARKER


def read_marker(directory):
    """The marker of ``directory`` as a dict, or None (absent or unreadable)."""
    try:
        doc = json.loads((Path(directory) / MARKER).read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return None
    return doc if isinstance(doc, dict) and doc.get("tool") == "mdo_ascent" else None


def _files(d):
    """Every file (and symlink, and empty folder) below ``d``, relative, as posix strings."""
    out = []
    for root, dirs, files in os.walk(d):
        rel = Path(root).relative_to(d)
        out += [(rel / f).as_posix() for f in files]
        out += [(rel / x).as_posix() for x in dirs if os.path.islink(os.path.join(root, x))]
        if not dirs and not files and rel != Path("."):
            out.append(rel.as_posix() + "/")
    return sorted(out)


def _legacy_summary(d):
    """summary.json of a result written before the marker (a dict with ``mdo_ascent_version``), or None."""
    try:
        doc = json.loads((d / "summary.json").read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return None
    return doc if isinstance(doc, dict) and "mdo_ascent_version" in doc else None


def _legacy_ok(summary):
    """Is a file one that a result without the marker wrote? Its summary.json ``files`` lists the figures
    (any ``plots/*.png`` when it has no such list)."""
    figures = (summary.get("files") or {}).get("plots") if isinstance(summary.get("files"), dict) else None
    if isinstance(figures, list):
        figures = set(map(str, figures))
        return lambda f: f in LEGACY_RUN_FILES and f != "plots" or f in figures
    return lambda f: (f in LEGACY_RUN_FILES and f != "plots"
                      or (f.startswith("plots/") and f.count("/") == 1 and f.endswith(".png")))


def _partial_result(d):
    """Only files that results.write_results writes (a temporary folder of a killed run)?"""
    return all(f in LEGACY_RUN_FILES or f == MARKER or (f.startswith("plots/") and f.count("/") == 1)
               or f == "plots/" for f in _files(d))


def launch_window_foreign(d):
    """Files of folder ``d`` that the launch-window command does not write (all of them are, for its folder)."""
    return [f for f in _files(d) if not _LAUNCH_WINDOW_FILE.match(f)]


def run_foreign(d):
    """Files of ``d`` that replacing it as a result of `mdo-ascent run` would lose ([] = replaceable)."""
    d = Path(d)
    files = _files(d)
    if not files:
        return []
    marker = read_marker(d)
    if marker is not None and marker.get("kind") == RUN:
        known = set(marker.get("files") or ()) | {MARKER}
        ok = lambda f: f in known                                       # noqa: E731
    elif _legacy_summary(d) is not None:
        ok = _legacy_ok(_legacy_summary(d))
    else:
        return files
    lw = d / LAUNCH_WINDOW_SUBDIR
    carried = lw.is_dir() and not lw.is_symlink() and not launch_window_foreign(lw)
    return [f for f in files if not ok(f) and not (carried and f.startswith(LAUNCH_WINDOW_SUBDIR + "/"))]


def carried_entries(d):
    """Entries of an earlier result ``d`` that belong to another command and move into the new result."""
    lw = Path(d) / LAUNCH_WINDOW_SUBDIR
    if lw.is_dir() and not lw.is_symlink() and not launch_window_foreign(lw):
        return [LAUNCH_WINDOW_SUBDIR]
    return []


# --- temporary names, stale leftovers ---------------------------------------------------------------

def temp_path(out, kind):
    """``.NAME.tmp-<pid>-<token>`` (kind "tmp") or ``.NAME.old-<pid>-<token>`` next to ``out``."""
    out = Path(out)
    return out.with_name(f".{out.name}.{kind}-{os.getpid()}-{uuid.uuid4().hex[:8]}")


def pid_alive(pid):
    """True unless process ``pid`` certainly does not exist (a pid of another user counts as alive)."""
    if pid == os.getpid() or os.name == "nt":      # Windows: os.kill(pid, 0) would terminate the process
        return True
    if pid <= 0:
        return False
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except OSError:
        return True
    return True


def _remove(p):
    if p.is_symlink() or not p.is_dir():
        p.unlink()
    else:
        shutil.rmtree(p)


def recover(out, say=None):
    """Clean up after runs killed while writing ``out``: remove their ``.NAME.tmp-*`` folders; if ``out`` is
    missing, restore the newest ``.NAME.old-*`` (the previous result, aside when the run was killed between
    the two renames); an ``.NAME.old-*`` next to an existing ``out`` is a replaced result whose removal was
    cut short: its launch-window folder moves into ``out`` (if ``out`` has none), then it is removed.
    Only leftovers of processes that are gone are touched. Returns the lines said."""
    out = Path(out)
    said = []

    def note(msg):
        said.append(msg)
        if say is not None:
            say(msg)

    try:
        entries = list(out.parent.iterdir())
    except OSError:
        return said
    olds = []
    for p in entries:
        m = _LEFTOVER.match(p.name)
        if m is None or m["name"] != out.name or pid_alive(int(m["pid"])):
            continue
        if m["kind"] == "tmp":
            if p.is_dir() and not p.is_symlink() and not _partial_result(p):
                note(f"left alone: {p} (holds files that results are not made of)")
                continue
            if _try_remove(p, note):
                note(f"removed {p}, the unfinished results of an interrupted run (process {m['pid']})")
        else:
            olds.append(p)
    olds.sort(key=lambda p: p.lstat().st_mtime)
    if olds and not os.path.lexists(out):
        newest = olds.pop()
        os.rename(newest, out)
        note(f"restored {out} from {newest.name}: a run was killed while replacing it")
        if olds:
            note("left alone (older results of interrupted runs): " + ", ".join(p.name for p in olds))
        return said
    for p in olds:
        if p.is_dir() and not p.is_symlink():
            if run_foreign(p):
                note(f"left alone: {p} (an earlier result holding files this tool did not write)")
                continue
            for name in carried_entries(p):
                if out.is_dir() and not os.path.lexists(out / name):
                    os.rename(p / name, out / name)
        if _try_remove(p, note):
            note(f"removed {p}, a replaced result left by an interrupted run (process {p.name.split('-')[-2]})")
    return said


def _try_remove(p, note):
    """Remove a leftover; one that cannot be removed (permissions) is said, never an error of the run."""
    try:
        _remove(p)
        return True
    except OSError as err:
        note(f"could not remove {p}: {err.strerror or err}")
        return False


# --- the checks ------------------------------------------------------------------------------------

def _check_parent(out):
    """The nearest existing ancestor of ``out`` must be a writable folder."""
    p = out.parent
    while not p.exists() and not p.is_symlink() and p != p.parent:
        p = p.parent
    if not p.is_dir():
        raise NotAFolderError(f"{out}: {p} is a file, not a folder")
    try:
        probe = tempfile.mkdtemp(prefix=".mdo-ascent-probe-", dir=p)
    except OSError as err:
        raise OutDirError(f"{out}: cannot write in {p}: {err.strerror or err}") from None
    os.rmdir(probe)


def _inside(path, folder):
    try:
        Path(path).resolve().relative_to(Path(folder).resolve())
        return True
    except ValueError:
        return False


def _named(files):
    shown = ", ".join(files[:_SHOW]) + (f" and {len(files) - _SHOW} more" if len(files) > _SHOW else "")
    return shown


def _check_common(out, mission_file):
    _check_parent(out)
    if os.path.lexists(out) and not out.is_dir():
        raise NotAFolderError(f"{out} exists and is not a folder")
    if out.is_dir():
        if mission_file is not None and os.path.exists(mission_file) and _inside(mission_file, out):
            raise OutDirError(f"{out} holds the mission file {mission_file}: refusing to write results there; "
                              "choose another --out")
        if _inside(Path.cwd(), out):
            raise OutDirError(f"{out} is the current folder or contains it: refusing to replace it; "
                              "choose another --out")


def check_out_dir(out, *, mission_file=None, say=None):
    """Refuse (`OutDirError`) an output directory of `mdo-ascent run` whose replacement would lose anything
    but an earlier result; clean the leftovers of killed runs first (`recover`). Returns ``out`` absolute."""
    out = Path(out).absolute()
    _check_parent(out)
    recover(out, say)
    _check_common(out, mission_file)
    if out.is_dir():
        foreign = run_foreign(out)
        if foreign:
            raise OutDirError(f"{out} holds files that mdo-ascent did not write ({_named(foreign)}): refusing to "
                              "replace it; choose another --out, or move them")
    return out


def check_progress_dir(progress):
    """``DIR.progress`` (a ladder's checkpoint) must be absent, or a folder of checkpoint files only."""
    progress = Path(progress).absolute()
    if os.path.lexists(progress) and not progress.is_dir():
        raise NotAFolderError(f"{progress} (the ladder's progress folder) exists and is not a folder")
    if progress.is_dir():
        foreign = [f for f in _files(progress) if f not in PROGRESS_FILES and not _PROGRESS_TMP.match(f)
                   and not f.startswith(PROGRESS_RUNS + "/")]
        if foreign:
            raise OutDirError(f"{progress} (the ladder's progress folder) holds other files ({_named(foreign)}): "
                              "refusing to use it; choose another --out, or move them")
    return progress


def remove_progress_dir(progress):
    """Remove the checkpoint files of ``DIR.progress`` and the folder if that empties it (never other files)."""
    progress = Path(progress)
    if not progress.is_dir():
        return
    for p in progress.iterdir():
        if p.name in PROGRESS_FILES or _PROGRESS_TMP.match(p.name):
            p.unlink(missing_ok=True)
    try:
        progress.rmdir()
    except OSError:
        pass


def check_launch_window_out(out, *, mission_file=None):
    """The launch-window command's folder: absent, empty, or holding only launch-window files."""
    out = Path(out).absolute()
    _check_common(out, mission_file)
    if out.is_dir():
        foreign = launch_window_foreign(out)
        if foreign:
            raise OutDirError(f"{out} holds files that are not launch-window results ({_named(foreign)}): "
                              "refusing to write into it; choose another --out")
    return out


# --- signals ---------------------------------------------------------------------------------------

class Terminated(BaseException):
    """SIGTERM turned into an exception (as SIGINT is KeyboardInterrupt) by `handle_sigterm`."""


EXIT_SIGINT, EXIT_SIGTERM = 128 + signal.SIGINT, 128 + signal.SIGTERM


def interrupt_exit_code(exc):
    return EXIT_SIGTERM if isinstance(exc, Terminated) else EXIT_SIGINT


def interrupt_name(exc):
    return "SIGTERM" if isinstance(exc, Terminated) else "SIGINT"


@contextmanager
def handle_sigterm():
    """While active (main thread only), SIGTERM raises `Terminated` in the main thread."""
    def raise_terminated(signum, frame):
        raise Terminated()

    try:
        previous = signal.signal(signal.SIGTERM, raise_terminated)
    except ValueError:              # not the main thread: leave the signal alone
        yield
        return
    try:
        yield
    finally:
        signal.signal(signal.SIGTERM, previous)


@contextmanager
def signals_deferred():
    """SIGINT and SIGTERM held back while the block runs, then acted on as they would have been: the swap of
    a results directory is never cut between its renames by a signal this process can catch. (Python-level
    handlers, main thread only: a signal mask would not do, the kernel may hand the signal to another thread.)"""
    held = []

    def hold(signum, frame):
        held.append(signum)

    previous = {}
    try:
        for sig in (signal.SIGINT, signal.SIGTERM):
            previous[sig] = signal.signal(sig, hold)
    except ValueError:              # not the main thread
        for sig, handler in previous.items():
            signal.signal(sig, handler)
        yield
        return
    try:
        yield
    finally:
        for sig, handler in previous.items():
            signal.signal(sig, handler)
        if held:
            handler = previous[held[0]]
            if callable(handler):
                handler(held[0], None)                  # KeyboardInterrupt, Terminated, ...
            elif handler == signal.SIG_DFL:
                os.kill(os.getpid(), held[0])           # what the signal would have done
