"""What a running fidelity ladder has done so far, on disk: nothing is lost when a run fails.

Every aero sample of the EIF loop stands for a CFD run or a wind-tunnel test, and a ladder runs for
minutes. `adaptive.run_ladder(checkpoint=DIR)` keeps two files in DIR up to date, each replaced
atomically (written to a temporary file, then renamed):

* ``ladder_progress.json``: ``status`` ("running", "done" or "failed: <error>"), ``levels`` (the records of
  the finished levels, as in summary.json), ``eif_history`` (every EIF iteration so far, the running
  level's included) and ``n_aero_samples``; rewritten after each level and each EIF iteration;
* ``aero_samples.csv``: every sample of the aero surfaces, ``mach,alpha_deg,CD,CL`` (the format of
  `surrogates.aero_data.TableAeroSource`, so it can be read back with ``read_aero_csv``), with a
  comment line saying which rows are the initial design and which the adaptive samples.

`mdo-ascent run` keeps them in ``<results dir>.progress/`` while a ladder runs and removes that
directory once the results are written (summary.json and aero_samples.csv then hold everything).
``mdo-ascent run --resume`` after a failure puts the mission's aero source behind that file
(`surrogates.aero_data.CachedAeroSource`): a rerun of the same mission and code asks for the same points
(the LHS design is seeded, the solves are deterministic), so they come from the file and only the points
after the failure are evaluated. The file keeps the earlier run's rows not asked for yet.
"""
from __future__ import annotations

import json
import os
import uuid
from pathlib import Path

import numpy as np

from . import constants as C

PROGRESS = "ladder_progress.json"
AERO_SAMPLES = "aero_samples.csv"


def _replace(path, text):
    """Write ``text`` to ``path`` atomically (temporary sibling, then os.replace)."""
    path = Path(path)
    tmp = path.with_name(f".{path.name}.tmp-{uuid.uuid4().hex[:8]}")
    try:
        tmp.write_text(text, encoding="utf-8")
        os.replace(tmp, path)
    finally:
        if tmp.exists():
            tmp.unlink()


def aero_samples_text(surrogate, n_initial, extra=None):
    """The samples of an `AeroSurrogate` as ``mach,alpha_deg,CD,CL`` CSV text (the first ``n_initial`` rows
    are the initial design, the rest adaptive samples, in the order they were added), followed by the
    ``extra`` samples, (mach, alpha rad, CD, CL) arrays (a resumed run's samples not asked for yet)."""
    n = surrogate.n_samples
    n_initial = min(int(n_initial), n)
    lines = [f"# mdo_ascent aero samples: rows 1-{n_initial} the initial design, "
             + (f"rows {n_initial + 1}-{n} adaptive (EIF) samples" if n > n_initial else "no adaptive samples"),
             "mach,alpha_deg,CD,CL"]
    rows = [surrogate.x[:, 0], surrogate.x[:, 1], surrogate.y["CD"], surrogate.y["CL"]]
    if extra is not None:               # drop rows the surrogate holds (read_aero_csv rejects duplicates)
        extra = [np.atleast_1d(np.asarray(a, dtype=float)) for a in extra]
        have = {(round(float(m), 12), round(float(a) / C.DEG, 12)) for m, a in surrogate.x}
        keep = np.array([(round(float(m), 12), round(float(a) / C.DEG, 12)) not in have
                         for m, a in zip(extra[0], extra[1])], dtype=bool)
        extra = [a[keep] for a in extra] if keep.size else extra
    if extra is not None and np.size(extra[0]):
        lines.append(f"# rows {n + 1}-{n + np.size(extra[0])}: samples of an earlier run not used yet (--resume)")
    for block in ([rows] + ([list(extra)] if extra is not None else [])):
        mach, alpha, cd, cl = (np.atleast_1d(np.asarray(a, dtype=float)) for a in block)
        for i in range(mach.size):
            vals = (mach[i], alpha[i] / C.DEG, cd[i], cl[i])
            lines.append(",".join(repr(float(v)) for v in vals))       # repr: round-trips exactly
    return "\n".join(lines) + "\n"


def write_aero_samples(surrogate, path, n_initial, extra=None):
    """Write `aero_samples_text` to ``path`` (atomically); returns the path."""
    _replace(path, aero_samples_text(surrogate, n_initial, extra))
    return Path(path)


class LadderCheckpoint:
    """The two progress files of a running ladder in ``directory`` (created if needed)."""

    def __init__(self, directory):
        self.dir = Path(directory)
        self.dir.mkdir(parents=True, exist_ok=True)

    @property
    def progress_path(self):
        return self.dir / PROGRESS

    @property
    def samples_path(self):
        return self.dir / AERO_SAMPLES

    def write(self, levels, eif_history=(), *, surrogate=None, n_initial=0, status="running", extra_samples=None,
              samples=None):
        """levels: `adaptive.LevelResult` of the finished levels; eif_history: EIF iterations of the running
        level (`adaptive.EIFIteration`) not yet in a LevelResult; surrogate: the aero surfaces (their
        samples go to aero_samples.csv, then ``extra_samples``: `aero_data.CachedAeroSource.unused`, the
        completed samples of a failed batch). ``samples`` (mach, alpha rad, CD, CL) without a surrogate: the
        completed samples of an initial design that failed part way."""
        hist = [h.record() for lv in levels for h in lv.eif_history] + [h.record() for h in eif_history]
        data = {"status": str(status), "levels": [lv.record() for lv in levels], "eif_history": hist,
                "n_aero_samples": int(surrogate.n_samples) if surrogate is not None else 0}
        _replace(self.progress_path, json.dumps(data, indent=1, default=_jsonable, allow_nan=True) + "\n")
        if surrogate is not None:
            write_aero_samples(surrogate, self.samples_path, n_initial, extra_samples)
        elif samples is not None and np.size(samples[0]):
            _replace(self.samples_path, raw_samples_text(samples))


def raw_samples_text(samples, note="samples of the initial design completed before it failed (--resume)"):
    """(mach, alpha rad, CD, CL) arrays as ``mach,alpha_deg,CD,CL`` CSV text."""
    mach, alpha, cd, cl = (np.atleast_1d(np.asarray(a, dtype=float)) for a in samples)
    lines = [f"# mdo_ascent aero samples: {note}", "mach,alpha_deg,CD,CL"]
    lines += [",".join(repr(float(v)) for v in (mach[i], alpha[i] / C.DEG, cd[i], cl[i])) for i in range(mach.size)]
    return "\n".join(lines) + "\n"


def _jsonable(obj):
    if isinstance(obj, np.generic):
        return obj.item()
    if isinstance(obj, np.ndarray):
        return obj.tolist()
    return str(obj)


def read_progress(directory):
    """The ``ladder_progress.json`` of ``directory`` as a dict."""
    return json.loads((Path(directory) / PROGRESS).read_text(encoding="utf-8"))


def failed_samples(source, err=None, with_log=False):
    """Samples to keep in the checkpoint beside the surrogate's: a resumed run's file rows not asked for
    yet (`CachedAeroSource.unused`), the completed samples of a failed call (`user_sources.AeroSampleError`
    ``completed``) and, with ``with_log`` (no surrogate yet), every sample the source logged. None if none."""
    parts = []
    if hasattr(source, "unused"):
        parts.append(source.unused())
    if with_log:
        smp = source.samples()
        parts.append((smp["mach"], smp["alpha"], smp["CD"], smp["CL"]))
    done = getattr(err, "completed", None)
    if done is not None and not with_log:
        parts.append(done)
    parts = [tuple(np.atleast_1d(np.asarray(a, float)) for a in p) for p in parts if np.size(p[0])]
    if not parts:
        return None
    arr = np.column_stack([np.concatenate([p[j] for p in parts]) for j in range(4)])
    _, first = np.unique(np.round(arr[:, :2], 12), axis=0, return_index=True)
    arr = arr[np.sort(first)]
    return tuple(arr[:, j] for j in range(4))
