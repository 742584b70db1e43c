"""One phase's ODE for `_collocation_hessian.CollocationHessian`: its inputs from outside and the constant
linear map T = dz / dx from the design variables to them (states, control values, parameters, time; read
back through the model's assembled Jacobian), the outputs read outside, the duration's defect terms, and its
place in the stacked problem (the ODE class on ``(first + len(dirs)) * num_nodes`` nodes) whose forward
differences of reverse products give the per-node second derivatives.
"""
import re

import numpy as np
from scipy.sparse import coo_matrix, csr_matrix


class NotApplicable(Exception):
    """The model is not one `CollocationHessian` can differentiate twice."""


#: ODE inputs' sources (output names in a Radau phase): linear in the design variables
_LINEAR_SOURCES = re.compile(r'\.(indep_states\.states:|control_comp\.control_values:|param_comp\.parameter_vals:|'
                             r'time\.(t|t_phase)$)')

class _PhaseODE:
    """One phase's ODE: its inputs from outside (z, node-major ``z[k * nz + j]``), its outputs read outside, the
    map T = dz / dx (scaled design variables; `_input_maps`), the phase duration's terms, and its place in the
    stacked problem (`CollocationHessian._stack`: block 0 the point seeded with the adjoint, block 1 the point
    seeded with the duration row's weights where the duration is a design variable, block ``first + i`` (first =
    2, or 1 without that block) the point with component ``dirs[i]`` perturbed)."""

    def __init__(self, driver, model, phase, ode):
        self.phase, self.ode, self.model = phase, ode, model
        nn = self.nn = ode.options['num_nodes']
        conns = model._conn_global_abs_in2out
        prefix = ode.pathname + '.'
        inputs, outputs = {}, {}
        for tgt, src in conns.items():
            if tgt.startswith(prefix) and not src.startswith(prefix):
                prom = ode._resolver.abs2prom(tgt, 'input')
                if prom not in inputs:
                    if not _LINEAR_SOURCES.search(src) and not src.startswith('_auto_ivc.'):
                        raise NotApplicable(f'{tgt} comes from {src}, not a state, control value, parameter or time')
                    inputs[prom] = tgt
            elif src.startswith(prefix) and not tgt.startswith(prefix):
                outputs.setdefault(ode._resolver.abs2prom(src, 'output'), src)
        self.inputs, self.outputs = inputs, outputs
        self.sizes = {}
        for p, t in inputs.items():
            shape = model._var_abs2meta['input'][t]['shape']
            if not shape or shape[0] != nn:
                raise NotApplicable(f'ODE input {t} of shape {shape} is not one value per node')
            self.sizes[p] = int(np.prod(shape[1:]))
        ranges = [model._outputs.get_range(n) for n in ode._var_abs2meta['output']]
        self.ode_range = (min(r[0] for r in ranges), max(r[1] for r in ranges))
        if self.ode_range[1] - self.ode_range[0] != sum(r[1] - r[0] for r in ranges):    # pragma: no cover
            raise NotApplicable(f'{ode.pathname}: outputs not contiguous')
        self.out_ranges = {p: model._outputs.get_range(a) for p, a in outputs.items()}
        names = list(inputs)
        self.nz = sum(self.sizes[p] for p in names)
        self.z_offset = dict(zip(names, np.cumsum([0] + [self.sizes[p] for p in names[:-1]]).tolist()))
        self.duration = self._duration(driver, model)
        self._match_idx = None          # (stacked, model) output positions that `matches` compares

    def _duration(self, driver, model):
        """None if the phase duration is not a design variable, else (its column, d t_duration / d x_scaled, its
        source, the defects: (defect range, rate output (promoted), node of each defect value, dt_dstau input,
        values per node))."""
        ph = self.phase.pathname
        src = model._conn_global_abs_in2out.get(f'{ph}.time.t_duration')
        col = next((driver._dv_slices[n].start for n, m in driver._designvars.items() if m['source'] == src), None)
        if col is None:
            return None
        defects = []
        colloc = f'{ph}.collocation_constraint'
        for tgt, s in model._conn_global_abs_in2out.items():
            if tgt.startswith(colloc + '.f_computed:'):
                state = tgt.split(':', 1)[1]
                shape = model._var_abs2meta['input'][tgt]['shape']
                pos, scale = _source_positions(model, tgt, s)
                defects.append((model._outputs.get_range(f'{colloc}.defects:{state}'),
                                self.ode._resolver.abs2prom(s, 'output'), pos, scale,
                                f'{colloc}.dt_dstau', int(np.prod(shape[1:]))))
        return col, float(_dv_factors(driver)[col]), src, defects

    @property
    def n_values(self):
        """Length of `values`: the per-node blocks, then the duration row (in z)."""
        nn, nz = self.nn, self.nz
        return nn * nz * nz + (nn * nz if self.duration is not None else 0)

    def hessian_map(self, offset):
        """(rows, cols, value index, weight) of every contribution of `values` (at ``offset``: the blocks
        ``hz[k, a, b]`` at ``(k * nz + a) * nz + b``, then the duration row ``c[k * nz + a]``) to H[row, col]."""
        nn, nz, T = self.nn, self.nz, self.T
        rows, cols, src, w = [], [], [], []
        coo = T.tocoo()
        node, comp = np.divmod(coo.row, nz)
        order = np.argsort(node, kind='stable')
        bounds = np.searchsorted(node[order], np.arange(nn + 1))
        for k in range(nn):            # T^T hz_k T: every pair of T's entries at node k
            e = order[bounds[k]:bounds[k + 1]]
            a, c, v = comp[e], coo.col[e], coo.data[e]
            rows.append(np.repeat(c, e.size))
            cols.append(np.tile(c, e.size))
            w.append(np.outer(v, v).ravel())
            src.append(offset + ((k * nz + np.repeat(a, e.size)) * nz + np.tile(a, e.size)))
        if self.duration is not None:
            col, factor = self.duration[:2]
            base = offset + nn * nz * nz
            # H[col, j] = factor * sum_i c[i] T[i, j], and H[j, col]
            rows += [np.full(coo.nnz, col), coo.col]
            cols += [coo.col, np.full(coo.nnz, col)]
            w += [factor * coo.data, factor * coo.data]
            src += [base + coo.row, base + coo.row]
        return (np.concatenate(rows), np.concatenate(cols), np.concatenate(src).astype(np.int64),
                np.concatenate(w))

    def set_inputs(self, out, step):
        """Write the stacked inputs into the stacked problem's output vector `out` (its independent variables);
        return the steps ``h[k, j]``."""
        nn, nz, K = self.nn, self.nz, self.K
        z = np.empty((nn, nz))
        for p, tgt in self.inputs.items():
            o = self.z_offset[p]
            z[:, o:o + self.sizes[p]] = self.model._inputs[tgt].reshape(nn, -1)
        h = step * np.maximum(1.0, np.abs(z))
        zs = np.broadcast_to(z, (K, nn, nz)).copy()
        for i, j in enumerate(self.dirs):
            zs[self.first + i, :, j] += h[:, j]
        for p, (s, e) in self.q_in.items():
            o = self.z_offset[p]
            out[s:e] = zs[:, :, o:o + self.sizes[p]].ravel()
        return h

    def matches(self, out, rtol=1e-8):
        """Whether the stacked problem's block 0 (output vector `out`) has the model's ODE outputs (to rtol)."""
        if self._match_idx is None:
            q_idx, m_idx = [], []
            for p, (s, e) in self.q_out.items():
                ms, me = self.out_ranges[p]
                q_idx.append(np.arange(s, s + me - ms))
                m_idx.append(np.arange(ms, me))
            self._match_idx = np.concatenate(q_idx), np.concatenate(m_idx)
        q_idx, m_idx = self._match_idx
        ref = self.model._outputs.asarray()[m_idx]
        return bool(np.all(np.abs(out[q_idx] - ref) <= rtol * np.abs(ref)))

    def set_seeds(self, seed, phi, ext):
        """The reverse seeds: ext at the outputs read outside the ODE (every block but 1); block 1: the
        duration row's weights ``-lambda_defect,k dt_dstau_k / t_duration`` at the rate outputs."""
        K = self.K
        for p, (s, e) in self.q_out.items():
            ms, me = self.out_ranges[p]
            size = me - ms
            blocks = seed[s:e].reshape(K, size)
            blocks[0] = ext[ms:me]
            blocks[self.first:] = ext[ms:me]
        if self.duration is not None:
            model = self.model
            _, _, src, defects = self.duration
            t_d = float(np.atleast_1d(model._abs_get_val(src))[0])
            for (ds, de), prom, idx, scale, dt_name, per_node in defects:
                s, e = self.q_out[prom]
                size = (e - s) // K
                dt = np.repeat(model._inputs[dt_name], per_node)
                np.add.at(seed[s + size:s + 2 * size], idx, -phi[ds:de] * dt * scale / t_d)

    def values(self, dres, h):
        """From the reverse products (`dres`, the stacked problem's residual vector): the symmetrised blocks
        sum_y ext_y d2y/dz2 per node, then the duration row in z."""
        nn, nz, K = self.nn, self.nz, self.K
        g = np.empty((K, nn, nz))
        for p, (s, e) in self.q_in.items():
            o = self.z_offset[p]
            g[:, :, o:o + self.sizes[p]] = dres[s:e].reshape(K, nn, -1)
        hz = np.zeros((nn, nz, nz))
        for i, j in enumerate(self.dirs):
            hz[:, :, j] = (g[self.first + i] - g[0]) / h[:, j:j + 1]
        hz = 0.5 * (hz + hz.transpose(0, 2, 1))
        return np.concatenate([hz.ravel(), g[1].ravel()]) if self.duration is not None else hz.ravel()


def _input_maps(driver, model, phases):
    """T (``nn * nz`` x n, CSR) of every phase: d z / d x_scaled, and the components of z that depend on x
    (`dirs`). The ODE inputs' sources are linear in x; their derivatives follow the model's assembled Jacobian
    back from the sources to the design variables (`_output_derivatives`)."""
    jac = model._assembled_jac
    if jac is None or getattr(model._linear_solver, '_lu', None) is None:
        raise NotApplicable("the model's linear solver keeps no factorisation of an assembled Jacobian")
    n = driver._n
    x_pos = np.empty(n, dtype=np.int64)             # each design variable entry's place in the output vector
    for name, sl in driver._dv_slices.items():
        meta = driver._designvars[name]
        x_pos[sl] = vector_positions(model, meta)
    for po in phases:
        po.src = []
        for p, tgt in po.inputs.items():
            src = model._conn_global_abs_in2out[tgt]
            if not src.startswith('_auto_ivc.'):
                s, _ = model._outputs.get_range(src)
                pos, scale = _source_positions(model, tgt, src)
                po.src.append((p, s + pos, scale))
    rows_all = np.concatenate([pos for po in phases for _, pos, _ in po.src] or [np.zeros(0, dtype=np.int64)])
    row_scale = np.concatenate([np.full(pos.size, sc) for po in phases for _, pos, sc in po.src] or [np.zeros(0)])
    dz = _output_derivatives(jac.get_dr_do_matrix().tocsr(), rows_all, x_pos, _dv_factors(driver))
    dz = (dz.multiply(row_scale[:, None])).tocsr()
    start = 0
    for po in phases:
        nn, nz = po.nn, po.nz
        rows, cols, vals = [np.zeros(0, dtype=np.int64)], [np.zeros(0, dtype=np.int64)], [np.zeros(0)]
        for p, pos, _ in po.src:
            block = dz[start:start + pos.size].tocoo()
            start += pos.size
            kk, jj = np.divmod(block.row, po.sizes[p])
            rows.append(kk * nz + po.z_offset[p] + jj)
            cols.append(block.col)
            vals.append(block.data)
        po.T = csr_matrix((np.concatenate(vals), (np.concatenate(rows), np.concatenate(cols))), shape=(nn * nz, n))
        po.T.eliminate_zeros()
        po.dirs = [j for j in range(nz) if po.T[j::nz].nnz]


def _output_derivatives(A, rows, x_pos, col_fac, depth=20):
    """d o[rows] / d x_scaled (sparse, len(rows) x n) for outputs o of an explicit feed-forward model whose
    assembled Jacobian is A (CSR; linearised, ``A[r, r] do_r + sum_c A[r, c] do_c = 0`` for a computed output),
    design variable entry j at output ``x_pos[j]`` (scaled by ``col_fac[j]``); independent outputs that are not
    design variables have zero derivatives. The outputs the rows depend on are collected backwards, then
    ``D = E + M D`` is iterated to its fixed point (M: the partials among them, nilpotent on an acyclic graph;
    E: the design variables' unit columns). NotApplicable beyond `depth` components."""
    n = x_pos.size
    is_x = np.zeros(A.shape[0], dtype=bool)
    is_x[x_pos] = True
    seen = np.zeros(A.shape[0], dtype=bool)
    frontier = np.unique(rows)
    seen[frontier] = True
    for _ in range(depth + 1):          # the outputs the rows depend on
        sub = A[frontier[~is_x[frontier]]].tocoo()
        new = np.unique(sub.col[~seen[sub.col]])
        if not new.size:
            break
        seen[new] = True
        frontier = new
    else:
        raise NotApplicable('an ODE input is more than a few components away from the design variables')
    S = np.flatnonzero(seen)
    local = np.full(A.shape[0], -1, dtype=np.int64)
    local[S] = np.arange(S.size)
    sub = A[S[~is_x[S]]].tocoo()
    r = np.flatnonzero(~is_x[S])[sub.row]
    off = S[r] != sub.col
    M = coo_matrix((-sub.data[off] / A.diagonal()[S[r[off]]], (r[off], local[sub.col[off]])),
                   shape=(S.size, S.size)).tocsr()
    xs = np.flatnonzero(is_x[S])
    col_at = np.empty(A.shape[0], dtype=np.int64)
    col_at[x_pos] = np.arange(n)
    E = coo_matrix((col_fac[col_at[S[xs]]], (xs, col_at[S[xs]])), shape=(S.size, n)).tocsr()
    D = E
    for _ in range(depth + 1):
        nxt = (E + M @ D).tocsr()
        if nxt.nnz == D.nnz and abs(nxt - D).max() == 0.0:
            break
        D = nxt
    else:
        raise NotApplicable('an ODE input is more than a few components away from the design variables')
    return D[local[rows]]


def _source_positions(model, tgt, src):
    """(positions, scale): the flat positions in output `src` of the values input `tgt` takes (its src_indices)
    and the unit conversion's factor d tgt / d src, checked against the values (NotApplicable where they do
    not match)."""
    from openmdao.utils.units import unit_conversion
    shape = model._var_abs2meta['output'][src]['shape']
    pos = np.arange(int(np.prod(shape))).reshape(shape)
    sil = model._var_abs2meta['input'][tgt].get('src_inds_list')
    for ind in sil or ():               # OpenMDAO Indexers, outermost promotion first
        pos = (pos.ravel() if ind._flat_src else pos)[ind()]
    pos = np.asarray(pos, dtype=np.int64).ravel()
    su = model._var_abs2meta['output'][src].get('units')
    tu = model._var_abs2meta['input'][tgt].get('units')
    scale, offset = unit_conversion(su, tu) if su and tu and su != tu else (1.0, 0.0)
    expect = (model._abs_get_val(src, flat=True)[pos] + offset) * scale
    if not np.allclose(expect, model._abs_get_val(tgt, flat=True), rtol=1e-12, atol=1e-300):
        raise NotApplicable(f'{tgt}: its values are not its source\'s at the src_indices found')
    return pos, float(scale)


def vector_positions(model, meta):
    """Positions in the model's output vector of a driver variable (design variable or response metadata:
    its source output at its indices)."""
    s, e = model._outputs.get_range(meta['source'])
    idx = np.arange(s, e)
    return idx if meta['indices'] is None else idx[meta['indices'].as_array()]


def _dv_factors(driver):
    """d x_model / d x_scaled of every design variable entry, in IPOPT's order."""
    fac = np.ones(driver._n)
    for name, sl in driver._dv_slices.items():
        scaler = driver._designvars[name].get('total_scaler')
        if scaler is not None:
            fac[sl] = 1.0 / np.broadcast_to(np.asarray(scaler, dtype=float), (sl.stop - sl.start,))
    return fac
