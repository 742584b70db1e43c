"""Dymos' control and state interpolation partials without per-call sparse-matrix construction.

Dymos 1.15 `ControlInterpComp.compute_partials` rebuilds, on every linearisation, ``kron(D, eye)`` and
``kron(D2, eye)`` for every control, scales their rows (``.multiply``), and for rate continuity multiplies
the selection matrix by the result (``dcmat.dot``), each a new SciPy sparse matrix with its index checks:
on Delta III (5 segments, four phases) 1,144 ``kron`` calls in one solve, ~10 % of the run under cProfile.
Only the row scaling ``dtau/dt`` (and its square) changes between calls, and every one of those partials is
linear in it: `FastControlInterpComp` keeps each product's nonzeros and row index (``kron``) or a fixed
sparse map from the row scaling to the product's nonzeros (the continuity defects), built once, so a call is
a few NumPy gathers and one sparse mat-vec per continuity partial. Same numbers (tests/drivers/
test_control_interp.py compares every sub-Jacobian with Dymos').

`fast_control_transcription(transcription)` gives a Dymos pseudospectral transcription (Radau,
Gauss-Lobatto, Birkhoff) whose phases use it; `mdo_ascent.trajectory.make_transcription` applies it.
Polynomial controls (and anything else this does not recognise) keep Dymos' own code.

`FastStateInterpComp` does the same for Dymos' `StateInterpComp` (Radau and Gauss-Lobatto): its partials
``kron(Ad, eye).multiply(dstau_dt)`` (and ``kron(Bi, eye).multiply(dt_dstau)`` for Gauss-Lobatto) built a new
sparse matrix per state and call (572 calls, 0.62 s of Delta III's 9.1 s solve under cProfile); here each is
the fixed nonzeros times the scaling gathered at their rows. The first call checks the result against Dymos'
own expression, bit for bit, and keeps Dymos' code for the component if they differ.
"""
import numpy as np
import scipy.sparse as sp
import dymos as dm
from dymos.transcriptions.common.control_comp import ControlInterpComp
from dymos.transcriptions.pseudospectral.components.state_interp_comp import StateInterpComp


def row_scaled_product_map(A, K):
    """
    The sparse map M with ``(A @ diag(s) @ K).data == M @ s`` for every row scaling ``s`` of K.

    The data are in the sorted CSR order of ``A @ K`` (the structure Dymos declares). Returns None if a
    nonzero of the product cancels exactly in ``A @ K`` (its structure would then depend on ``s``).
    """
    A = sp.coo_matrix(A)
    K = sp.csr_matrix(K)
    K.sort_indices()
    ref = sp.csr_matrix(A @ K)
    ref.sort_indices()
    counts = np.diff(K.indptr)[A.col]
    a_idx = np.repeat(np.arange(A.nnz), counts)
    k_idx = np.repeat(K.indptr[A.col], counts) + np.arange(counts.sum()) - np.repeat(np.cumsum(counts) - counts,
                                                                                   counts)
    n_cols = np.int64(K.shape[1])
    key = A.row[a_idx].astype(np.int64) * n_cols + K.indices[k_idx]
    ref_key = np.repeat(np.arange(ref.shape[0], dtype=np.int64), np.diff(ref.indptr)) * n_cols + ref.indices
    pos = np.searchsorted(ref_key, key)
    if ref_key.size == 0 or np.any(pos >= ref_key.size) or np.any(ref_key[np.minimum(pos, ref_key.size - 1)] != key):
        return None
    return sp.csr_matrix((A.data[a_idx] * K.data[k_idx], (pos, A.col[a_idx])), shape=(ref.nnz, K.shape[0]))


class FastControlInterpComp(ControlInterpComp):
    """`ControlInterpComp` whose ``compute_partials`` reuses structures built at the first call."""

    def _rate_maps(self, name, size):
        """Per control: for the rate and the second rate, (kron data, row of each nonzero, continuity map)."""
        maps = getattr(self, '_fast_rate_maps', None)
        if maps is None:
            maps = self._fast_rate_maps = {}
        if name not in maps:
            _, D_de, D2_de, S = self._matrices['full']
            eye = sp.eye(size, format='csr')
            entry = []
            for D, cnty in ((D_de, self._is_rate_cnty(name)), (D2_de, self._is_rate2_cnty(name))):
                K = sp.kron(D, eye, format='csr')
                rows = np.repeat(np.arange(K.shape[0]), np.diff(K.indptr))
                M = row_scaled_product_map(self._dcnty_dnode_vals_kron_eye[size], K) if cnty else None
                entry.append((K.data.copy(), rows, M, K if cnty and M is None else None))
            _, Scs = S.nonzero()
            rs = np.repeat(np.reshape(Scs, (-1, 2)), size, axis=0).ravel()
            cs = np.tile(np.repeat(np.arange(size, dtype=int), 2), S.shape[0])
            maps[name] = (entry, rs, cs)
        return maps[name]

    def compute_partials(self, inputs, partials):
        """Dymos' partials (same values), from the structures of `_rate_maps`."""
        control_options = self.options['control_options']
        if any(o['control_type'] != 'full' for o in control_options.values()):
            return super().compute_partials(inputs, partials)
        _, D_de, D2_de, _ = self._matrices['full']
        num_control_input_nodes = self.options['grid_data'].subset_num_nodes['control_input']
        dtau_dt = np.reciprocal(inputs['dt_dstau'])
        dtau_dt2 = dtau_dt ** 2
        dtau_dt3 = dtau_dt ** 3
        for name, options in control_options.items():
            size = int(np.prod(options['shape']))
            control_name = self._input_names[name]
            (rate, rate2), rs, cs = self._rate_maps(name, size)
            u_flat = np.reshape(inputs[control_name], (num_control_input_nodes, size))
            d_dt = (-D_de.dot(u_flat) * dtau_dt2[:, np.newaxis], -2.0 * (D2_de.dot(u_flat) * dtau_dt3[:, np.newaxis]))
            scale = (np.repeat(dtau_dt.ravel(), size), np.repeat(dtau_dt2.ravel(), size))
            names = ((self._output_rate_names[name], self._output_boundary_rate_names[name],
                      self._output_rate_cnty_defect_names[name], self._is_rate_cnty(name)),
                     (self._output_rate2_names[name], self._output_boundary_rate2_names[name],
                      self._output_rate2_cnty_defect_names[name], self._is_rate2_cnty(name)))
            for (out, boundary, cnty_name, cnty), (data, rows, M, K), d, s in zip(names, (rate, rate2), d_dt, scale):
                partials[out, control_name] = data * s[rows]
                partials[out, 'dt_dstau'] = d.ravel()
                bnd = partials[boundary, 'dt_dstau']
                full = partials[out, 'dt_dstau']
                bnd[:size] = full[:size]
                bnd[-size:] = full[-size:]
                if cnty:
                    partials[cnty_name, 'dt_dstau'] = d[rs, cs]
                    partials[cnty_name, 'dt_dstau'][::2] *= -1
                    if M is not None:
                        partials[cnty_name, control_name] = M @ s
                    else:       # a cancelling product: Dymos' own expression
                        result = self._dcnty_dnode_vals_kron_eye[size].dot(K.multiply(s[:, np.newaxis]))
                        result.sort_indices()
                        partials[cnty_name, control_name] = result.data
                bnd = partials[boundary, control_name]
                full = partials[out, control_name]
                half = bnd.size // 2
                bnd[:half] = full[:half]
                bnd[-half:] = full[-half:]


class FastStateInterpComp(StateInterpComp):
    """`StateInterpComp` whose row-scaled partials reuse each Kronecker product's nonzeros and rows."""

    def _scaled_rows(self, key, name):
        """(nonzeros, row of each nonzero) of ``self.jacs[key][name]`` in its stored (declared) order."""
        cache = self.__dict__.setdefault('_fast_scaled_rows', {})
        if (key, name) not in cache:
            K = self.jacs[key][name]
            cache[key, name] = (K.data.copy(), np.repeat(np.arange(K.shape[0]), np.diff(K.indptr)))
        return cache[key, name]

    def _scaled(self, key, name, scale):
        """``self.jacs[key][name].multiply(scale[:, None]).data`` for a row scaling ``scale``."""
        data, rows = self._scaled_rows(key, name)
        return data * scale[rows]

    def _fast_partials(self, inputs, partials):
        ndn = self.options['grid_data'].subset_num_nodes['state_disc']
        Ad = self.matrices['Ad']
        gl = self.options['transcription'] == 'gauss-lobatto'
        dt_dstau = inputs['dt_dstau']
        dstau_dt = np.reciprocal(dt_dstau)
        dstau_dt2 = dstau_dt ** 2
        for name in self.options['state_options']:
            size = self.sizes[name]
            xdotc_name, xd_name = self.xdotc_str[name], self.xd_str[name]
            xd = np.reshape(inputs[xd_name], (ndn, size))
            partials[xdotc_name, 'dt_dstau'] = (-Ad.dot(xd) * dstau_dt2[:, np.newaxis]).ravel()
            if gl:
                xc_name, fd_name = self.xc_str[name], self.fd_str[name]
                fd = np.reshape(inputs[fd_name], (ndn, size))
                partials[xc_name, 'dt_dstau'] = self.matrices['Bi'].dot(fd).ravel()
                partials[xc_name, fd_name] = self._scaled('Bi', name, np.repeat(dt_dstau, size))
                # Dymos scales by the reciprocal of the repeated dt_dstau here (the same numbers)
                partials[xdotc_name, xd_name] = self._scaled('Ad', name, np.reciprocal(np.repeat(dt_dstau, size)))
            else:
                partials[xdotc_name, xd_name] = self._scaled('Ad', name, np.repeat(dstau_dt, size))

    def compute_partials(self, inputs, partials):
        """Dymos' partials (the same values), from the structures of `_scaled_rows`."""
        checked = self.__dict__.get('_fast_checked')
        if checked is None:
            self._fast_partials(inputs, partials)
            fast = {k: np.array(partials[k], copy=True) for k in self._declared_keys()}
            super().compute_partials(inputs, partials)
            checked = self._fast_checked = all(np.array_equal(fast[k], partials[k]) for k in fast)
            return
        if checked:
            self._fast_partials(inputs, partials)
        else:
            super().compute_partials(inputs, partials)

    def _declared_keys(self):
        keys = []
        for name in self.options['state_options']:
            keys += [(self.xdotc_str[name], 'dt_dstau'), (self.xdotc_str[name], self.xd_str[name])]
            if self.options['transcription'] == 'gauss-lobatto':
                keys += [(self.xc_str[name], 'dt_dstau'), (self.xc_str[name], self.fd_str[name])]
        return keys


class FastControlsMixin:
    """Transcription mixin: the phase's ``control_comp`` is a `FastControlInterpComp` and its
    ``state_interp`` a `FastStateInterpComp`."""

    def setup_controls(self, phase):
        super().setup_controls(phase)
        _swap(phase, 'control_comp', ControlInterpComp, FastControlInterpComp)

    def setup_ode(self, phase):
        super().setup_ode(phase)
        _swap(phase, 'state_interp', StateInterpComp, FastStateInterpComp)


def _swap(phase, name, dymos_class, fast_class):
    """The phase's subsystem ``name``, if it is exactly Dymos' ``dymos_class``, becomes a ``fast_class``."""
    comp = getattr(phase._subsystems_allprocs.get(name), 'system', None)
    if comp is not None and type(comp) is dymos_class:
        comp.__class__ = fast_class


class Radau(FastControlsMixin, dm.Radau):
    """`dymos.Radau` with `FastControlInterpComp`."""


class GaussLobatto(FastControlsMixin, dm.GaussLobatto):
    """`dymos.GaussLobatto` with `FastControlInterpComp`."""


class Birkhoff(FastControlsMixin, dm.Birkhoff):
    """`dymos.Birkhoff` with `FastControlInterpComp`."""


_FAST = {dm.Radau: Radau, dm.GaussLobatto: GaussLobatto, dm.Birkhoff: Birkhoff}


def fast_control_transcription(transcription):
    """`transcription` (a Dymos Radau, GaussLobatto or Birkhoff instance) made to use `FastControlInterpComp`
    (its class becomes the subclass of the same name here); any other transcription is returned as it is."""
    fast = _FAST.get(type(transcription))
    if fast is not None:
        transcription.__class__ = fast
    return transcription
