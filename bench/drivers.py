"""Benchmark IpoptDriver against SLSQP (om.ScipyOptimizeDriver) on two Dymos examples.

Run from the repository root::

    /work/venv/bin/python bench/drivers.py [--only ssto|reentry] [--hessian fd-colored]
                                           [--segments N] [--no-slsqp]

For the Dymos SSTO example (linear-tangent-free, Gauss-Lobatto 12x3) and the shuttle reentry
(Betts: t_f 2008.59 s, crossrange 34.1412 deg; Radau 15x3) it prints wall time, iterations and
objective for each driver and the SLSQP/IPOPT time ratio.  Timings on a shared machine are noisy.
"""
import argparse
import contextlib
import io
import os
import tempfile
import time

import numpy as np
import openmdao.api as om
import dymos as dm

from mdo_ascent.drivers import make_driver

BETTS_REENTRY = {'time': 2008.59, 'theta_deg': 34.1412}


def build_ssto(driver, num_segments=12, name='bench_ssto'):
    """Dymos SSTO example (dymos/examples/ssto/doc/test_doc_ssto_earth.py), min time to orbit."""
    from dymos.examples.ssto.launch_vehicle_ode import LaunchVehicleODE

    p = om.Problem(model=om.Group(), name=name, reports=False)
    p.driver = driver
    traj = dm.Trajectory()
    phase = dm.Phase(ode_class=LaunchVehicleODE,
                     transcription=dm.GaussLobatto(num_segments=num_segments, order=3,
                                                   compressed=False))
    traj.add_phase('phase0', phase)
    p.model.add_subsystem('traj', traj)
    phase.set_time_options(fix_initial=True, duration_bounds=(10, 500))
    phase.add_state('x', fix_initial=True, ref=1.0E5, defect_ref=10000.0, rate_source='xdot')
    phase.add_state('y', fix_initial=True, ref=1.0E5, defect_ref=10000.0, rate_source='ydot')
    phase.add_state('vx', fix_initial=True, ref=1.0E3, defect_ref=1000.0, rate_source='vxdot')
    phase.add_state('vy', fix_initial=True, ref=1.0E3, defect_ref=1000.0, rate_source='vydot')
    phase.add_state('m', fix_initial=True, ref=1.0E3, defect_ref=100.0, rate_source='mdot')
    phase.add_control('theta', units='rad', lower=-1.57, upper=1.57, targets=['theta'])
    phase.add_parameter('thrust', units='N', opt=False, val=2100000.0, targets=['thrust'])
    phase.add_boundary_constraint('y', loc='final', equals=1.85E5, linear=True)
    phase.add_boundary_constraint('vx', loc='final', equals=7796.6961)
    phase.add_boundary_constraint('vy', loc='final', equals=0)
    phase.add_objective('time', loc='final', scaler=0.01)
    p.model.linear_solver = om.DirectSolver()
    p.setup(check=False)
    phase.set_time_val(initial=0.0, duration=150.0)
    phase.set_state_val('x', [0, 1.15E5])
    phase.set_state_val('y', [0, 1.85E5])
    phase.set_state_val('vy', [1.0E-6, 0])
    phase.set_state_val('m', [117000, 1163])
    phase.set_control_val('theta', [1.5, -0.76])
    phase.set_parameter_val('thrust', 2.1, units='MN')
    return p


def build_reentry(driver, num_segments=15, order=3, name='bench_reentry'):
    """Dymos shuttle reentry, max crossrange without heating limit (Betts' unconstrained case)."""
    from dymos.examples.shuttle_reentry.shuttle_ode import ShuttleODE

    p = om.Problem(model=om.Group(), name=name, reports=False)
    p.driver = driver
    traj = p.model.add_subsystem('traj', dm.Trajectory())
    phase0 = traj.add_phase('phase0', dm.Phase(
        ode_class=ShuttleODE, transcription=dm.Radau(num_segments=num_segments, order=order)))
    phase0.set_time_options(fix_initial=True, units='s', duration_ref=200)
    phase0.add_state('h', fix_initial=True, fix_final=True, units='ft', rate_source='hdot',
                     targets=['h'], lower=0, ref0=75000, ref=300000, defect_ref=1000)
    phase0.add_state('gamma', fix_initial=True, fix_final=True, units='rad',
                     rate_source='gammadot', targets=['gamma'],
                     lower=-89. * np.pi / 180, upper=89. * np.pi / 180)
    phase0.add_state('phi', fix_initial=True, fix_final=False, units='rad',
                     rate_source='phidot', lower=0, upper=89. * np.pi / 180)
    phase0.add_state('psi', fix_initial=True, fix_final=False, units='rad',
                     rate_source='psidot', targets=['psi'], lower=0, upper=90. * np.pi / 180)
    phase0.add_state('theta', fix_initial=True, fix_final=False, units='rad',
                     rate_source='thetadot', targets=['theta'],
                     lower=-89. * np.pi / 180, upper=89. * np.pi / 180)
    phase0.add_state('v', fix_initial=True, fix_final=True, units='ft/s',
                     rate_source='vdot', targets=['v'], lower=500, ref0=2500, ref=25000)
    phase0.add_control('alpha', units='rad', opt=True,
                       lower=-np.pi / 2, upper=np.pi / 2, targets=['alpha'])
    phase0.add_control('beta', units='rad', opt=True,
                       lower=-89 * np.pi / 180, upper=1 * np.pi / 180, targets=['beta'])
    phase0.add_objective('theta', loc='final', ref=-0.01)
    p.setup(check=False)
    phase0.set_time_val(initial=0, duration=2000, units='s')
    phase0.set_state_val('h', [260000, 80000], units='ft')
    phase0.set_state_val('gamma', [-1 * np.pi / 180, -5 * np.pi / 180], units='rad')
    phase0.set_state_val('phi', [0, 75 * np.pi / 180], units='rad')
    phase0.set_state_val('psi', [90 * np.pi / 180, 10 * np.pi / 180], units='rad')
    phase0.set_state_val('theta', [0, 25 * np.pi / 180], units='rad')
    phase0.set_state_val('v', [25600, 2500], units='ft/s')
    phase0.set_control_val('alpha', [17.4 * np.pi / 180, 17.4 * np.pi / 180], units='rad')
    phase0.set_control_val('beta', [-75 * np.pi / 180, 0 * np.pi / 180], units='rad')
    return p


def _driver(kind, hessian='limited-memory'):
    if kind == 'ipopt':
        return make_driver('ipopt', hessian=hessian, print_results=False)
    return make_driver('slsqp', maxiter=500, tol=1e-8, disp=False)


def _iterations(driver):
    if hasattr(driver, 'ipopt_iterations'):
        return driver.ipopt_iterations
    res = getattr(driver, '_scipy_optimize_result', None)
    return getattr(res, 'nit', -1)


def run_case(example, kind, hessian='limited-memory', num_segments=None):
    """Build and solve one example with one driver; return a dict of results."""
    build = {'ssto': build_ssto, 'reentry': build_reentry}[example]
    kwargs = {} if num_segments is None else {'num_segments': num_segments}
    tag = kind if kind == 'slsqp' else f'{kind}_{hessian}'
    quiet = io.StringIO()   # Dymos/OpenMDAO coloring summaries
    with contextlib.redirect_stdout(quiet):
        p = build(_driver(kind, hessian), name=f'bench_{example}_{tag}', **kwargs)
        t0 = time.perf_counter()
        result = p.run_driver()
        wall = time.perf_counter() - t0
    if example == 'ssto':
        objective = float(p.get_val('traj.phase0.timeseries.time')[-1, 0])
        extra = ''
    else:
        objective = float(p.get_val('traj.phase0.timeseries.theta', units='deg')[-1, 0])
        tf = float(p.get_val('traj.phase0.timeseries.time')[-1, 0])
        extra = f't_f {tf:.2f} s'
    n_dv = sum(m['size'] for m in p.driver._designvars.values())
    out = dict(example=example, driver=kind if kind == 'slsqp' else f'ipopt/{hessian}',
               wall=wall, iterations=_iterations(p.driver), objective=objective,
               success=bool(result.success), extra=extra, n_dv=n_dv)
    if kind == 'ipopt':
        out['timings'] = dict(p.driver.timings)
    p.cleanup()
    return out


def _print(row):
    print(f"  {row['driver']:<24s} success={row['success']!s:<5s} wall {row['wall']:7.2f} s  "
          f"iterations {row['iterations']:5d}  objective {row['objective']:.8f}  {row['extra']}")
    if 'timings' in row:
        t = row['timings']
        print(f"  {'':24s} (model {t['model']:.2f} s, totals {t['totals']:.2f} s, "
              f"hessian {t['hessian']:.2f} s, setup {t['setup']:.2f} s)")


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--only', choices=('ssto', 'reentry'), default=None)
    parser.add_argument('--hessian', action='append', default=None,
                        help="IpoptDriver hessian option(s) to run (default limited-memory; "
                             "repeatable, e.g. --hessian limited-memory --hessian fd-colored)")
    parser.add_argument('--segments', type=int, default=None)
    parser.add_argument('--no-slsqp', action='store_true')
    args = parser.parse_args()
    hessians = args.hessian or ['limited-memory']

    examples = [args.only] if args.only else ['ssto', 'reentry']
    with tempfile.TemporaryDirectory() as tmp:
        cwd = os.getcwd()
        os.chdir(tmp)  # OpenMDAO writes <name>_out directories and coloring files
        try:
            for ex in examples:
                rows = [run_case(ex, 'ipopt', h, args.segments) for h in hessians]
                print(f"{ex} ({rows[0]['n_dv']} design variables)")
                for r in rows:
                    _print(r)
                if not args.no_slsqp:
                    s = run_case(ex, 'slsqp', num_segments=args.segments)
                    _print(s)
                    for r in rows:
                        rel = abs(r['objective'] - s['objective']) / max(abs(s['objective']),
                                                                         1e-12)
                        print(f"  SLSQP/{r['driver']} wall-time ratio {s['wall'] / r['wall']:.2f}"
                              f"  relative objective difference {rel:.2e}")
                if ex == 'reentry':
                    print(f"  Betts: t_f {BETTS_REENTRY['time']} s, crossrange "
                          f"{BETTS_REENTRY['theta_deg']} deg")
        finally:
            os.chdir(cwd)


if __name__ == '__main__':
    main()
