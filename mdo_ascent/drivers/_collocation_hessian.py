"""Exact Hessian of the Lagrangian of a Dymos Radau NLP from its ODEs' per-node second derivatives, for
`IpoptDriver` (``hessian='collocation'``).

IPOPT's Lagrangian (driver-scaled) is ``L = sigma f(x) + lambda^T g(x)``. In a Radau transcription every
nonlinearity sits in the phases' ODEs, evaluated node by node, except the product ``dt_dstau * f`` of the
collocation defects ``(D x)_k - dt_dstau_k f(z_k)`` (``dt_dstau`` proportional to the phase duration): the
rest (state and control interpolation of values, timeseries, path and boundary constraints, continuity,
linkages) is linear. With ``z = T x`` the ODE inputs at the nodes (states, control values, parameters, the
time: a constant linear map, `_collocation_nodes`) and ``phi_y`` the adjoint of L with respect to the ODE
outputs ``y`` taken outside the ODE (one transposed solve with the model's factored Jacobian), the Hessian is

    H = T^T blockdiag_k( sum_y phi_y,k d2 y_k / dz_k^2 ) T  +  the duration row and column
        -sum_k lambda_defect,k (dt_dstau_k / t_duration) (d f_k / dz_k) T.

The per-node blocks come from one run and one reverse product of a copy of each phase's ODE on
``(2 + n_z) x num_nodes`` nodes (``1 + n_z`` without a free duration). Block 0: the point, seeded with phi;
block 1, where the duration is a design variable: the point, seeded with the duration row's weights; then one
block per input component j, moved at every node. A forward difference of the reverse products gives column j
of every node's block at once. Cost: about one model linearisation per
Hessian, instead of one per color of `_hessian.LagrangianHessian` ('fd-colored').

Applies (else `NotApplicable`) to a single-process model whose components outside the phases' ODEs are the
Radau transcription's own, independent variables, Dymos linkages, and ExecComps of sums and differences;
whose ODE inputs come from states, control values, parameters or the time; and whose linear solver keeps a
factorisation of the assembled Jacobian (``_lu``: `linear.FeedForwardDirectSolver`, `om.DirectSolver`).
"""
import itertools
import re
import time

import numpy as np
import openmdao.api as om
from openmdao.core.analysis_error import AnalysisError
from scipy.sparse import csr_matrix

from mdo_ascent.drivers._callbacks import EvalFailed
from mdo_ascent.drivers._collocation_nodes import (NotApplicable, _input_maps, _PhaseODE,  # noqa: F401 - API
                                                  vector_positions)

#: components outside the ODEs that are linear in their inputs (class names: Dymos 1.15, OpenMDAO 3.45, ours),
#: or whose nonlinearity is the defect product handled here (StateInterpComp's D x / dt_dstau times dt_dstau)
_LINEAR_COMPONENTS = frozenset((
    'IndepVarComp', '_AutoIndepVarComp', 'ParameterComp', 'TimeComp', 'ControlInterpComp',
    'FastControlInterpComp', 'StateIndependentsComp', 'StateInterpComp', 'FastStateInterpComp',
    'TimeseriesOutputComp', 'CollocationComp', 'RadauPSContinuityComp', 'ContinuityCompBase',
    'PhaseLinkageComp'))

_STACKS = itertools.count(1)        # names of the stacked problems (OpenMDAO warns on a repeated name)

_SUM_EXPR = re.compile(r'^\s*[A-Za-z_]\w*\s*=\s*[-+]?\s*[A-Za-z_]\w*(\s*[-+]\s*[A-Za-z_]\w*)*\s*$')


def _mirror_switches(ode, copy):
    """Give every component of the stacked `copy` of a phase's ODE the boolean options its counterpart in the
    model's `ode` has now: switches set after the model's set-up (`kriging_aero.unread_std_off` switches the
    Kriging variance off where nothing reads it, about half of that component's cost) reach the copy too. Only
    booleans: no option sized by the node count is touched (the copy has more nodes); the copy's outputs are
    checked against the model's at every Hessian (`_PhaseODE.matches`)."""
    start = len(ode.pathname) + 1
    comps = {c.pathname[start:]: c for c in ode.system_iter(recurse=True, typ=om.ExplicitComponent)}
    start = len(copy.pathname) + 1
    for c in copy.system_iter(recurse=True, typ=om.ExplicitComponent):
        twin = comps.get(c.pathname[start:])
        if twin is None:
            continue
        for key in c.options:
            val = twin.options[key] if key in twin.options else None
            if isinstance(val, bool) and c.options[key] is not val:
                c.options[key] = val


class CollocationHessian:
    """
    Hessian callbacks (``hessianstructure``, ``hessian``) for cyipopt.

    Parameters
    ----------
    driver : IpoptDriver
        The driver, after its Jacobian structure was built and the model run at the initial point.
    step : float
        Relative forward-difference step of the ODE inputs (``max(1, |z|) * step``).
    """

    def __init__(self, driver, step=1e-7):
        import dymos as dm
        self._drv = driver
        self._step = step
        problem = driver._problem()
        model = self._model = problem.model
        if model.comm.size != 1:
            raise NotApplicable('the model runs on several processes')
        phases = [s for s in model.system_iter(recurse=True, typ=dm.Phase)]
        if not phases:
            raise NotApplicable('no Dymos phase in the model')
        for ph in phases:
            tx = ph.options['transcription']
            if not isinstance(tx, dm.Radau):
                raise NotApplicable(f'phase {ph.pathname}: transcription {type(tx).__name__}, not Radau')
        odes = [ph._get_subsystem('rhs_all') for ph in phases]
        prefixes = tuple(o.pathname + '.' for o in odes)
        ode_paths = {o.pathname for o in odes}
        for comp in model.system_iter(recurse=True, typ=om.ExplicitComponent):
            if comp.pathname in ode_paths or comp.pathname.startswith(prefixes):
                continue
            name = type(comp).__name__
            if name == 'ExecComp' and all(_SUM_EXPR.match(e) for e in comp._exprs):
                continue
            if name not in _LINEAR_COMPONENTS:
                raise NotApplicable(f'{comp.pathname} ({name}) is outside the ODEs and may be nonlinear')
        if any(True for _ in model.system_iter(recurse=True, typ=om.ImplicitComponent)):
            raise NotApplicable('the model has implicit components')
        self._phases = [_PhaseODE(driver, model, ph, ode) for ph, ode in zip(phases, odes)]
        driver._ensure_totals(driver._x_model)         # the model linearised at a real point (IPOPT's first)
        _input_maps(driver, model, self._phases)
        self._out_mask = np.ones(len(model._outputs), dtype=bool)       # outputs outside every ODE
        for po in self._phases:
            s, e = po.ode_range
            self._out_mask[s:e] = False
        self._stack(problem)
        self._build_seed_map()
        self._build_structure()

    def _stack(self, problem):
        """One problem holding every phase's ODE class on ``(first + len(dirs)) * num_nodes`` nodes."""
        q = om.Problem(reports=False, comm=self._model.comm, name=f'{problem._name}_hessian_{next(_STACKS)}',
                       work_dir=problem.options['work_dir'])
        for i, po in enumerate(self._phases):
            po.first = 1 if po.duration is None else 2         # block 1: the duration row's seeds
            po.K = po.first + len(po.dirs)
            q.model.add_subsystem(f'p{i}', po.phase.options['ode_class'](
                num_nodes=po.K * po.nn, **po.phase.options['ode_init_kwargs']))
        q.setup(check=False)
        q.final_setup()
        for i, po in enumerate(self._phases):
            _mirror_switches(po.ode, q.model._get_subsystem(f'p{i}'))
        res = q.model._resolver
        for i, po in enumerate(self._phases):
            po.q_in = {p: q.model._outputs.get_range(res.source(f'p{i}.{p}')) for p in po.inputs}
            po.q_out = {p: q.model._outputs.get_range(res.prom2abs(f'p{i}.{p}', 'output')) for p in po.outputs}
            po._match_idx = None
        self._q = q

    def _build_seed_map(self):
        """Positions in the model's output vector of the objective and nonlinear constraints (in IPOPT's
        order), with the factor from a scaled response to its model value (units and driver scaling)."""
        drv, model = self._drv, self._model
        pos, fac = [], []
        for name in drv._nl_responses:
            meta = drv._responses[name]
            idx = vector_positions(model, meta)
            scaler = meta.get('total_scaler')
            pos.append(idx)
            fac.append(np.broadcast_to(1.0 if scaler is None else np.asarray(scaler, dtype=float), idx.shape))
        self._seed_pos = np.concatenate(pos)
        self._seed_fac = np.concatenate(fac).astype(float)
        if self._seed_pos.size != 1 + drv._m_nl:        # pragma: no cover - sanity check
            raise NotApplicable('responses do not match the NLP layout')

    def _build_structure(self):
        """The lower triangle's (rows, cols) and the linear map `_P` from the phases' values (`_PhaseODE.values`)
        to it."""
        n = self._drv._n
        parts, offset = [], 0
        for po in self._phases:
            parts.append(po.hessian_map(offset))
            offset += po.n_values
        rows, cols, src, w = (np.concatenate(a) for a in zip(*parts))
        keep = rows >= cols             # the symmetric H's lower triangle (both triangles are listed)
        flat = rows[keep].astype(np.int64) * n + cols[keep]
        uniq, slot = np.unique(flat, return_inverse=True)
        self._hrows, self._hcols = (a.astype(np.int32) for a in np.divmod(uniq, n))
        self._P = csr_matrix((w[keep], (slot, src[keep])), shape=(uniq.size, offset))
        self.nnz = uniq.size

    # ------------------------------------------------------------------------------------------------------
    def hessianstructure(self):
        """Lower-triangular (rows, cols) of the Hessian of the Lagrangian."""
        return self._hrows, self._hcols

    def adjoint(self, lam_nl, obj_factor):
        """(phi, ext): the adjoint of L (scaled multipliers) with respect to every output of the model at the
        point of the last linearisation, and its part from outside the ODEs."""
        model = self._model
        lu = getattr(model._linear_solver, '_lu', None)
        jac = model._assembled_jac
        A = jac.get_dr_do_matrix() if jac is not None else None
        if lu is None or A is None:
            raise NotApplicable("the model's linear solver keeps no factorisation of an assembled Jacobian")
        b = np.zeros(A.shape[0])
        np.add.at(b, self._seed_pos, np.concatenate([[obj_factor], lam_nl]) * self._seed_fac)
        d = np.sign(A.diagonal()[0])        # explicit components: A = d (I - P), P the partials between outputs
        phi = d * lu.solve(b, 'T')
        ext = b - d * (A.T @ (phi * self._out_mask))
        return phi, ext

    @property
    def model(self):
        """The model this Hessian differentiates."""
        return self._model

    def _run_stack(self):
        """Write the stacked inputs and run the stacked problem; the steps of every phase."""
        q = self._q.model
        out = q._outputs.asarray()
        steps = [po.set_inputs(out, self._step) for po in self._phases]
        try:
            q.run_solve_nonlinear()
        except AnalysisError:
            q._clear_iprint()
            raise EvalFailed() from None
        return steps

    def hessian(self, x, lagrange, obj_factor):
        """Values of the lower triangle of the Hessian of the Lagrangian at x."""
        drv = self._drv

        def _h(x):
            t0 = time.perf_counter()
            drv._ensure_totals(x)
            phi, ext = self.adjoint(np.asarray(lagrange)[:drv._m_nl], obj_factor)
            q = self._q.model
            out, seed = q._outputs.asarray(), q._vectors['output']['linear'].asarray()
            steps = self._run_stack()
            if not all(po.matches(out) for po in self._phases):
                # the stacked copy computes other numbers than the model's ODE (an option or a table of the
                # model changed since it was built): build it again, once
                self._stack(self._drv._problem())
                q = self._q.model
                out, seed = q._outputs.asarray(), q._vectors['output']['linear'].asarray()
                steps = self._run_stack()
                if not all(po.matches(out) for po in self._phases):
                    raise RuntimeError(f"{self._drv.msginfo}: hessian='collocation': the copy of the phases' "
                                       "ODEs does not reproduce the model's ODE outputs")
            q.run_linearize()
            seed[:] = 0.0
            for po in self._phases:
                po.set_seeds(seed, phi, ext)
            seed *= -1.0                # OpenMDAO's reverse seeds are minus the outputs' adjoints
            q.run_solve_linear('rev')
            dres = q._vectors['residual']['linear'].asarray()
            vals = np.concatenate([po.values(dres, h) for po, h in zip(self._phases, steps)])
            drv.timings['hessian'] += time.perf_counter() - t0
            return self._P @ vals

        return drv._guard(_h, x)
