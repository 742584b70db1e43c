"""What the ``run`` command prints: the progress lines of a solve, the summary of its results, the fidelity-ladder
table and the 'cannot fly this mission' report."""
from __future__ import annotations

from ..constraint_report import format_constraints


def _fmt(x):
    try:
        return f"{float(x):.6e}"
    except (TypeError, ValueError):
        return "-" if x is None else str(x)


def print_progress(*args, **kwargs):
    """Progress callback for trajectory.solve: one line per iteration.

    Accepts either one mapping (keys ``iteration``, ``objective``, ``infeasibility``, optional
    ``stage``/``message`` and ``objective_value``/``objective_units``/``objective_name``: the objective in
    the mission's units, printed instead of the driver-scaled one), keyword arguments with those names, or positional
    ``(iteration, objective, infeasibility)``.
    """
    if len(args) == 1 and isinstance(args[0], str) and not kwargs:
        print(f"  {args[0]}", flush=True)
        return
    if len(args) == 1 and isinstance(args[0], dict):
        info = dict(args[0])
    else:
        info = dict(zip(("iteration", "objective", "infeasibility"), args))
    info.update(kwargs)
    if "message" in info and "iteration" not in info:
        print(f"  {info['message']}", flush=True)
        return
    stage = f"[{info['stage']}] " if info.get("stage") is not None else ""
    if info.get("objective_value") is not None:       # the objective in the mission's units (final mass, kg)
        obj = (f"{info.get('objective_name', 'objective')} {float(info['objective_value']):.3f} "
               f"{info.get('objective_units', '')}".rstrip())
    else:
        obj = f"objective {_fmt(info.get('objective'))} (scaled)"
    print(f"  {stage}iter {info.get('iteration', '-'):>5}  {obj}"
          f"  infeasibility {_fmt(info.get('infeasibility'))}", flush=True)


def _num(x, fmt):
    return "n/a" if x is None else format(x, fmt)


def format_summary(summary, out_dir):
    """Short human summary of summary.json content."""
    t = summary.get("terminal") or {}
    s = summary.get("simulate_terminal_error") or {}
    if "crossrange_deg" in summary:                 # a reentry run (mdo_ascent.reentry)
        return _format_reentry_summary(summary, out_dir)
    levels = summary.get("levels") or []
    iterations = f"{summary.get('nlp_iterations')} NLP iterations"
    if len(levels) > 1:                 # a ladder: the last level's count, the ladder's, the ladder's wall time
        total = summary.get("nlp_iterations_ladder", sum(lv.get("nlp_iterations", 0) for lv in levels))
        iterations += f" in the last level, {total} in the ladder"
    lines = [
        f"mission      {summary['mission']}: {'converged' if summary['converged'] else 'NOT converged'}"
        + (f" ({summary['message']})" if summary.get("message") else ""),
        f"final mass   {_num(summary.get('final_mass_kg'), '.1f')} kg",
        f"final time   {_num(summary.get('final_time_s'), '.2f')} s"
        f"   ({iterations}, {_num(summary.get('wall_time_s'), '.1f')} s wall)",
        f"orbit        h {_num(t.get('altitude_km'), '.2f')} km, a {_num(t.get('a_km'), '.2f')} km,"
        f" e {_num(t.get('e'), '.5f')}, i {_num(t.get('i_deg'), '.3f')} deg,"
        f" RAAN {_num(t.get('raan_deg'), '.3f')} deg, argp {_num(t.get('argp_deg'), '.3f')} deg",
    ]
    if s:
        lines.append(_format_simulation(s))
    cons = format_constraints(summary.get("constraints") or [])
    if cons:
        lines.append(cons)
    lines.append(f"results in   {out_dir}")
    return "\n".join(lines)


def _format_simulation(s):
    """The explicit simulation's terminal errors in m, m/s, kg and the grid verdict in words."""
    if "error" in s:
        return f"simulation   failed: {s['error']}"
    text = (f"simulation   terminal error {_num(s.get('position_m'), '.3g')} m, {_num(s.get('velocity_m_s'), '.3g')} m/s,"
            f" {_num(s.get('mass_kg'), '.3g')} kg")
    if "adequate" in s:
        text += (f": grid {'adequate' if s['adequate'] else 'NOT adequate'} (thresholds "
                 f"{_num(s.get('threshold_position_m'), '.3g')} m, {_num(s.get('threshold_velocity_m_s'), '.3g')} m/s)")
    return text


def _format_reentry_summary(summary, out_dir):
    t = summary.get("terminal") or {}
    qmax = summary.get("max_heat_flux") or {}
    return "\n".join([
        f"mission      {summary['mission']}: {'converged' if summary['converged'] else 'NOT converged'}"
        + (f" ({summary['message']})" if summary.get("message") else ""),
        f"final time   {_num(summary.get('final_time_s'), '.2f')} s"
        f"   ({summary.get('nlp_iterations')} NLP iterations, {_num(summary.get('wall_time_s'), '.1f')} s wall)",
        f"range        crossrange {_num(summary.get('crossrange_deg'), '.4f')} deg"
        f" ({_num(summary.get('crossrange_km'), '.1f')} km), downrange {_num(summary.get('downrange_km'), '.1f')} km",
        f"heating      max heat flux {_num(qmax.get('BTU/ft**2/s'), '.3f')} BTU/ft^2/s"
        f" ({_num(None if qmax.get('W/m**2') is None else qmax['W/m**2'] / 1e3, '.1f')} kW/m^2)",
        f"terminal     h {_num(t.get('altitude_km'), '.3f')} km, v {_num(t.get('speed_m_s'), '.1f')} m/s,"
        f" fpa {_num(t.get('fpa_deg'), '.3f')} deg"]
        + [line for line in format_constraints(summary.get("constraints") or []).splitlines()
           if not line.startswith("terminal")]             # the terminal state is the line above
        + [f"results in   {out_dir}"])


def format_levels(summary):
    """One line per fidelity level of a ladder run (summary.json ``levels``), or "" without a ladder."""
    levels = summary.get("levels") or []
    if not levels:
        return ""
    lines = [f"{'level':52s} {'seg':>6s} {'final mass kg':>14s} {'conv':>5s} {'NLP it':>7s} {'wall s':>8s} "
             f"{'aero':>5s}"]
    for lv in levels:
        seg = (f"{lv['loop_segments']}->{lv.get('num_segments')}" if lv.get("loop_segments")
               else str(lv.get("num_segments") or "-"))
        if lv.get("skipped"):           # not run: "-" in every column, not "NO" under conv
            lines.append(f"{str(lv.get('name'))[:52]:52s} {'-':>6s} {'-':>14s} {'-':>5s} {'-':>7s} {'-':>8s} "
                         f"{'-':>5s}   ({lv.get('note')})")
            continue
        lines.append(f"{str(lv.get('name'))[:52]:52s} {seg:>6s} {_num(lv.get('final_mass_kg'), '14.3f')} "
                     f"{'yes' if lv.get('converged') else 'NO':>5s} {lv.get('nlp_iterations', 0):7d} "
                     f"{_num(lv.get('wall_time_s'), '8.1f')} {lv.get('n_aero_samples', 0):5d}"
                     + (f"   ({lv['note']})" if lv.get("note") else ""))
    hist = summary.get("eif_history") or []
    added = sum(len(h.get("new_samples") or []) for h in hist)
    if hist:
        cycles = sum(1 for h in hist if h.get("new_samples"))
        stops = [h["stop"] for h in hist if h.get("stop")]
        lines.append(f"EIF adaptive sampling: {added} samples in {cycles} iterations; "
                     f"stop: {'; then '.join(stops) or '-'}")
    return "\n".join(lines)


def format_infeasibility(report):
    """The 'cannot fly this mission' report."""
    lines = [f"verdict: {report.get('verdict')}",
             f"best constraint violation reached: {_fmt(report.get('max_violation'))}",
             f"worst constraint: {report.get('worst_constraint')}"]
    for d in report.get("details") or []:
        lines.append(f"  {d}")
    return "\n".join(lines)
