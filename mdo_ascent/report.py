"""report.html: one self-contained page per run (opens from disk, no server, nothing fetched).

Summary, constraints with margins, events, dropped stages, the fidelity levels of a ladder, every figure of
plots/ embedded as a base64 PNG, the mission file echoed and the versions of the software that produced
it. A few lines of inline script only count the figures that decoded (``data-figures`` /
``data-figures-loaded`` on <body>) and any script error (``data-errors``), for the test in headless
Chromium.
"""
from __future__ import annotations

import base64
import html
import platform
import sys
from pathlib import Path

REPORT = "report.html"

_CSS = """
body{font-family:system-ui,sans-serif;margin:2em auto;max-width:1100px;color:#222}
h1{font-size:1.5em}h2{font-size:1.2em;border-bottom:1px solid #ccc;margin-top:2em}
table{border-collapse:collapse;margin:.5em 0;font-size:.9em}td,th{border:1px solid #ccc;padding:2px 8px}
th{background:#f2f2f2;text-align:left}td.n{text-align:right;font-variant-numeric:tabular-nums}
tr.active td{background:#fff1e0}figure{margin:1em 0}figure img{max-width:100%;border:1px solid #eee}
pre{background:#f7f7f7;padding:1em;overflow:auto;font-size:.85em}
"""

_SCRIPT = """
window.onerror=function(){var b=document.body;b.dataset.errors=(+(b.dataset.errors||0))+1;};
window.addEventListener('load',function(){var im=Array.prototype.slice.call(document.images);
document.body.dataset.figures=im.length;
document.body.dataset.figuresLoaded=im.filter(function(i){return i.complete&&i.naturalWidth>0;}).length;});
"""


def _e(x):
    return html.escape("" if x is None else str(x))


def _num(x, fmt=".4g"):
    if x is None:
        return "n/a"
    if isinstance(x, bool):
        return "yes" if x else "no"
    try:
        return format(float(x), fmt)
    except (TypeError, ValueError):
        return _e(x)


def _table(header, rows, classes=None):
    out = ["<table><tr>" + "".join(f"<th>{_e(h)}</th>" for h in header) + "</tr>"]
    for k, row in enumerate(rows):
        cls = f' class="{classes[k]}"' if classes and classes[k] else ""
        cells = "".join(f'<td class="n">{_num(c)}</td>' if isinstance(c, (int, float)) and not isinstance(c, bool)
                        else f"<td>{_num(c) if isinstance(c, bool) else _e(c)}</td>" for c in row)
        out.append(f"<tr{cls}>{cells}</tr>")
    out.append("</table>")
    return "\n".join(out)


def versions():
    """{package: version} of the software that produced the run: a package's ``__version__`` where this process
    imported it, else its installed distribution's (never imported for it: matplotlib's import is 0.15 s in a
    command whose figures another process drew)."""
    from importlib import metadata

    from . import __version__
    out = {"mdo_ascent": __version__, "python": platform.python_version()}
    for mod in ("openmdao", "dymos", "numpy", "scipy", "matplotlib"):
        try:
            out[mod] = sys.modules[mod].__version__ if mod in sys.modules else metadata.version(mod)
        except Exception:  # noqa: BLE001 - a version we cannot read is left out
            pass
    return out


def _summary_rows(s):
    t = s.get("terminal") or {}
    rows = [("converged", bool(s.get("converged"))), ("message", s.get("message")),
            ("final mass [kg]", s.get("final_mass_kg")), ("final time [s]", s.get("final_time_s")),
            ("NLP iterations", s.get("nlp_iterations"))]
    if "nlp_iterations_ladder" in s:
        rows.append(("NLP iterations, whole ladder", s["nlp_iterations_ladder"]))
    rows.append(("wall time [s]", s.get("wall_time_s")))
    for k in ("altitude_km", "a_km", "e", "i_deg", "raan_deg", "argp_deg", "speed_m_s", "fpa_deg"):
        if t.get(k) is not None:
            rows.append((f"terminal {k}", t[k]))
    sim = s.get("simulate_terminal_error") or {}
    for k in ("position_m", "velocity_m_s", "mass_kg", "adequate"):
        if k in sim:
            rows.append((f"simulation {k}", sim[k]))
    physics = (s.get("mission_details") or {}).get("physics")
    if physics:
        rows.append(("physics of the answer", ", ".join(f"{k} {v}" for k, v in physics.items())))
    return rows


def render(summary, figures, mission_text=None):
    """The page (str). summary: summary.json's content; figures: [(title, PNG path)]; mission_text: the
    mission file as written (or None)."""
    s = summary
    parts = [f"<!DOCTYPE html><html lang=\"en\"><head><meta charset=\"utf-8\"><title>{_e(s.get('mission'))}: "
             f"mdo-ascent report</title><style>{_CSS}</style><script>{_SCRIPT}</script></head><body>",
             f"<h1>{_e(s.get('mission'))}: {'converged' if s.get('converged') else 'NOT converged'}</h1>",
             "<h2>Summary</h2>", _table(("quantity", "value"), _summary_rows(s))]
    cons = s.get("constraints") or []
    if cons:
        parts += ["<h2>Constraints</h2>",
                  "<p>margin: room left to the limit (negative: violated); for a terminal condition, the "
                  "residual. Active: on the limit with a nonzero multiplier.</p>",
                  _table(("constraint", "sense", "limit", "reached", "units", "t [s]", "phase", "margin", "active"),
                         [(c["name"], c["sense"], c["limit"], c["extreme"], c["units"], c["t_s"], c["phase"],
                           c["margin"], bool(c["active"])) for c in cons],
                         ["active" if c["active"] and c["sense"] != "=" else "" for c in cons])]
    ev = s.get("events") or []
    if ev:
        parts += ["<h2>Events</h2>", _table(
            ("event", "phase", "t [s]", "altitude [km]", "speed [m/s]", "speed rel. [m/s]", "mass [kg]"),
            [(e["name"], e["phase"], e["t_s"], e["altitude_km"], e["speed_m_s"], e["speed_relative_m_s"],
              e["mass_kg"]) for e in ev])]
    drops = [d for d in s.get("dropped_stages") or [] if "name" in d]
    if drops:
        parts += ["<h2>Dropped stages</h2>",
                  "<p>Ballistic flight with drag from separation to the ground (the vehicle's reference area and "
                  "drag model, alpha 0).</p>", _table(
                      ("body", "separation [s]", "mass [kg]", "impact lat [deg]", "impact lon [deg]",
                       "downrange [km]", "impact [s]", "note"),
                      [(d["name"], d.get("t_separation_s"), d.get("mass_kg"), d.get("impact_lat_deg"),
                        d.get("impact_lon_deg"), d.get("downrange_km"), d.get("t_impact_s"), d.get("note", ""))
                       for d in drops])]
    levels = s.get("levels") or []
    if levels:
        parts += ["<h2>Fidelity levels</h2>", _table(
            ("level", "segments", "final mass [kg]", "converged", "NLP iterations", "wall [s]", "aero samples"),
            [(lv.get("name"), lv.get("num_segments"), lv.get("final_mass_kg"), bool(lv.get("converged")),
              lv.get("nlp_iterations"), lv.get("wall_time_s"), lv.get("n_aero_samples")) for lv in levels])]
    if figures:
        parts.append("<h2>Figures</h2>")
        for title, path in figures:
            data = base64.b64encode(Path(path).read_bytes()).decode("ascii")
            parts.append(f'<figure id="fig-{_e(Path(path).stem)}"><img alt="{_e(title)}" '
                         f'src="data:image/png;base64,{data}"><figcaption>{_e(title)}</figcaption></figure>')
    if mission_text is not None:
        parts += ["<h2>Mission file</h2>",
                  f"<p>{_e((s.get('mission_details') or {}).get('file'))}</p><pre>{_e(mission_text)}</pre>"]
    parts += ["<h2>Versions</h2>", _table(("software", "version"), sorted(versions().items())),
              "</body></html>"]
    return "\n".join(parts)


def write_report(path, summary, figure_paths, mission_file=None):
    """Write report.html; figure_paths: the PNG files (their names become the captions)."""
    text = None
    if mission_file:
        try:
            text = Path(mission_file).read_text(encoding="utf-8")
        except OSError:
            text = None
    figures = [(Path(p).stem.replace("_", " "), p) for p in figure_paths]
    Path(path).write_text(render(summary, figures, text), encoding="utf-8")
    return Path(path)
