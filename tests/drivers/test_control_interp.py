"""FastControlInterpComp: the same control-interpolation partials as Dymos' ControlInterpComp."""
import dymos as dm
import numpy as np
import openmdao.api as om
import pytest
import scipy.sparse as sp
from dymos.examples.brachistochrone.brachistochrone_ode import BrachistochroneODE
from dymos.transcriptions.common.control_comp import ControlInterpComp
from dymos.transcriptions.pseudospectral.components.state_interp_comp import StateInterpComp
from numpy.testing import assert_allclose

from mdo_ascent.drivers.control_interp import Radau as FastRadau
from mdo_ascent.drivers.control_interp import (FastControlInterpComp, FastStateInterpComp,
                                               fast_control_transcription, row_scaled_product_map)
from mdo_ascent.trajectory import make_transcription


def test_row_scaled_product_map_gives_the_scaled_product():
    rng = np.random.default_rng(3)
    A = sp.random(7, 12, density=0.3, random_state=1, format='csr')
    K = sp.random(12, 9, density=0.3, random_state=2, format='csr')
    M = row_scaled_product_map(A, K)
    s = rng.uniform(0.5, 2.0, 12)
    ref = sp.csr_matrix(A @ sp.diags(s) @ K)
    ref.sort_indices()
    assert_allclose(M @ s, ref.data, rtol=1e-14)


def test_row_scaled_product_map_refuses_a_cancelling_product():
    A = sp.csr_matrix(np.array([[1.0, -1.0]]))
    K = sp.csr_matrix(np.array([[1.0], [1.0]]))       # A @ K == 0, A @ diag(s) @ K != 0 in general
    assert row_scaled_product_map(A, K) is None


def _brachistochrone_phase(tx, **theta_options):
    """A problem (not set up) with Dymos' brachistochrone phase on ``tx``: states x, y, v, control theta."""
    prob = om.Problem(reports=False)
    phase = dm.Phase(ode_class=BrachistochroneODE, transcription=tx)
    prob.model.add_subsystem('phase0', phase)
    phase.set_time_options(fix_initial=True, duration_bounds=(0.5, 10))
    for s in ('x', 'y', 'v'):
        phase.add_state(s, fix_initial=True)
    phase.add_control('theta', units='deg', lower=0.01, upper=179.9, **theta_options)
    phase.add_objective('time', loc='final')
    return prob, phase


class _ContinuityRadau(FastRadau):
    """Radau whose control comp also computes the continuity defects (Dymos' radau_new does; dm.Radau not)."""

    def setup_controls(self, phase):
        super().setup_controls(phase)
        phase._subsystems_allprocs['control_comp'].system.options['compute_continuity'] = True


@pytest.mark.parametrize('kind', ['radau', 'gl', 'continuity'])
def test_same_partials_as_dymos(kind):
    if kind == 'continuity':
        tx = _ContinuityRadau(num_segments=4, order=3, compressed=True)
    else:
        tx = fast_control_transcription(dm.Radau(num_segments=4, order=3, compressed=True) if kind == 'radau'
                                        else dm.GaussLobatto(num_segments=4, order=3, compressed=True))
    prob, phase = _brachistochrone_phase(tx, rate_continuity=True, rate2_continuity=True)
    phase.add_control('extra', shape=(2,), units='m', opt=True, continuity=True)     # a vector control
    prob.setup(force_alloc_complex=True)
    rng = np.random.default_rng(0)
    prob.set_val('phase0.t_duration', 1.7)
    prob.set_val('phase0.controls:theta', rng.uniform(5, 100, prob.get_val('phase0.controls:theta').shape))
    prob.set_val('phase0.controls:extra', rng.uniform(-3, 3, prob.get_val('phase0.controls:extra').shape))
    prob.run_model()
    comp = prob.model.phase0.control_comp
    assert type(comp) is FastControlInterpComp

    def partials():
        comp.run_linearize()
        return {k: np.array(m['val'], copy=True) for k, m in comp._subjacs_info.items()}

    fast = partials()
    comp.__class__ = ControlInterpComp
    ref = partials()
    comp.__class__ = FastControlInterpComp
    assert fast.keys() == ref.keys()
    for key in ref:
        assert_allclose(fast[key], ref[key], rtol=1e-14, atol=1e-14, err_msg=str(key))
    assert any(np.any(ref[k] != 0) and 'rate' in k[0] and 'controls:extra' in k[1] for k in ref)
    if kind == 'continuity':
        assert any(np.any(ref[k] != 0) and 'rate2_continuity_defects' in k[0] and 'controls:theta' in k[1] for k in ref)


def test_make_transcription_uses_it():
    class Grid:
        transcription, order = 'radau', 3
    tx = make_transcription(Grid, 3)
    assert isinstance(tx, dm.Radau) and type(tx) is not dm.Radau


def _brachistochrone(tx):
    prob, _ = _brachistochrone_phase(tx)
    prob.setup()
    rng = np.random.default_rng(1)
    prob.set_val('phase0.t_duration', 1.7)
    for s in ('x', 'y', 'v'):
        prob.set_val(f'phase0.states:{s}', rng.uniform(0.5, 9.0, prob.get_val(f'phase0.states:{s}').shape))
    prob.set_val('phase0.controls:theta', rng.uniform(5, 100, prob.get_val('phase0.controls:theta').shape))
    prob.run_model()
    return prob, prob.model.phase0.state_interp


@pytest.mark.parametrize('kind', ['radau', 'gl'])
def test_state_interp_same_partials_as_dymos(kind):
    tx = fast_control_transcription(dm.Radau(num_segments=3, order=3, compressed=True) if kind == 'radau'
                                    else dm.GaussLobatto(num_segments=3, order=3, compressed=True))
    prob, comp = _brachistochrone(tx)
    assert type(comp) is FastStateInterpComp

    def partials():
        comp.run_linearize()
        return {k: np.array(m['val'], copy=True) for k, m in comp._subjacs_info.items()}

    first = partials()                  # the checking call: Dymos' values are the ones written
    assert comp._fast_checked is True   # the fast path matched Dymos' bit for bit and is used from now on
    prob.set_val('phase0.t_duration', 2.9)      # another row scaling
    prob.run_model()
    fast = partials()
    comp.__class__ = StateInterpComp
    ref = partials()
    comp.__class__ = FastStateInterpComp
    assert fast.keys() == ref.keys() == first.keys()
    for key in ref:
        assert_allclose(fast[key], ref[key], rtol=1e-15, atol=0, err_msg=str(key))
    scaled = [k for k in ref if 'state_disc' in k[1] and np.any(ref[k] != first[k])]
    assert scaled, 'the duration must change the state-interpolation partials'


def test_state_interp_keeps_dymos_code_when_the_check_fails(monkeypatch):
    prob, comp = _brachistochrone(fast_control_transcription(dm.Radau(num_segments=3, order=3)))

    def wrong(self, inputs, partials):
        for name in self.options['state_options']:
            partials[self.xdotc_str[name], self.xd_str[name]] = 0.0

    monkeypatch.setattr(FastStateInterpComp, '_fast_partials', wrong)
    comp.run_linearize()
    assert comp._fast_checked is False
    got = {k: np.array(m['val'], copy=True) for k, m in comp._subjacs_info.items()}
    comp.__class__ = StateInterpComp
    comp.run_linearize()
    for key, m in comp._subjacs_info.items():
        assert_allclose(got[key], m['val'], rtol=0, atol=0, err_msg=str(key))
