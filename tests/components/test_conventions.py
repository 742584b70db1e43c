"""Conventions every component keeps (docs/components.md, STYLE.md sec. 6): each option has a type (or a
validator) and a desc; each variable has a desc, and units unless it is one of the dimensionless quantities
listed here. Also the options of AscentODE."""
import openmdao.api as om
import pytest

from mdo_ascent import components as comps
from mdo_ascent.odes import AscentODE

NN = 3
BETTS = dict(qa_coeffs=[1.0672181, -0.19213774e-1, 0.21286289e-3, -0.10117249e-5], qr_coeff=17700.0,
             v_exponent=3.07, v_ref=1.0e4)
FACTORIES = {
    "AirdataComp": lambda: comps.AirdataComp(num_nodes=NN),
    "BankLiftComp": lambda: comps.BankLiftComp(num_nodes=NN),
    "BettsHeatingComp": lambda: comps.BettsHeatingComp(num_nodes=NN, **BETTS),
    "GlideEOMComp": lambda: comps.GlideEOMComp(num_nodes=NN, reference_area=250.0),
    "GreatCircleRangeComp": lambda: comps.GreatCircleRangeComp(num_nodes=NN, lat0=0.1, lon0=0.2, heading0=0.3),
    "LoadFactorComp": lambda: comps.LoadFactorComp(num_nodes=NN, reference_area=250.0),
    "PolynomialAeroComp": lambda: comps.PolynomialAeroComp(num_nodes=NN, cl_coeffs=[-0.2, 0.03],
                                                           cd_coeffs=[0.08, -0.006, 0.0006]),
    "RangeComp": lambda: comps.RangeComp(num_nodes=NN, r0=[6.5e6, 0.0, 0.0], heading0=[0.0, 1.0, 0.0]),
    "SphericalGlideEOMComp": lambda: comps.SphericalGlideEOMComp(num_nodes=NN, reference_area=250.0),
    "AltitudeComp": lambda: comps.AltitudeComp(num_nodes=NN, output_rate=True),
    "AnalyticAeroComp": lambda: comps.AnalyticAeroComp(num_nodes=NN, output_cl_derivatives=True),
    "ConstantAeroComp": lambda: comps.ConstantAeroComp(num_nodes=NN, output_cl_derivatives=True),
    "EOMComp": lambda: comps.EOMComp(num_nodes=NN, reference_area=10.0),
    "ExponentialAtmosphereComp": lambda: comps.ExponentialAtmosphereComp(num_nodes=NN, output_rate=True),
    "MSISAtmosphereComp": lambda: comps.MSISAtmosphereComp(num_nodes=NN, latitude_deg=28.5, longitude_deg=-80.6,
                                                           output_rate=True),
    "GravityComp": lambda: comps.GravityComp(num_nodes=NN, model="j2"),
    "LiftRateComp": lambda: comps.LiftRateComp(num_nodes=NN),
    "LoadsComp": lambda: comps.LoadsComp(num_nodes=NN, reference_area=10.0),
    "OrbitalElementsComp": lambda: comps.OrbitalElementsComp(num_nodes=NN),
    "RelativeAirflowComp": lambda: comps.RelativeAirflowComp(num_nodes=NN),
    "StabilityComp": lambda: comps.StabilityComp(num_nodes=NN, tau=2.0, reference_area=10.0, delta_max=0.1,
                                                 lcp_over_lg=0.3),
    "ThrustComp": lambda: comps.ThrustComp(num_nodes=NN, thrust_design=2e6, p_design=1e5, exit_area=2.0,
                                           isp_vac=300.0),
    "VectorNormComp": lambda: comps.VectorNormComp(num_nodes=NN),
    "WindComp": lambda: comps.WindComp(num_nodes=NN, profile=comps.representative_profile(), output_rate=True),
}


# dimensionless by definition (docs/components.md: "-"): Mach, coefficients, unit directions, W, e, load factor
DIMENSIONLESS = {"mach", "CD", "CL", "CL_mach", "d", "l", "u", "u_norm", "W", "e", "e_vec", "load_factor"}
# duck-typed options, validated in setup instead of by type
UNTYPED = {("RangeComp", "r0"), ("RangeComp", "heading0"),                # any 3-vector
           ("AscentODE", "engine"), ("AscentODE", "wind_profile"),        # EquivalentEngine / Engine, WindProfile
           ("AscentODE", "aero_factory")}                                # any callable


def _check_options(name, system, base):
    inherited = set(base().options._dict)
    for opt, meta in system.options._dict.items():
        if opt in inherited:
            continue
        assert meta["desc"], f"{name} option {opt}: no desc"
        typed = meta["types"] is not None or meta["values"] is not None or meta["check_valid"] is not None
        assert typed != ((name, opt) in UNTYPED), f"{name} option {opt}: types"


def test_every_component_is_covered():
    exported = {n for n in comps.__all__ if n.endswith("Comp")}
    assert exported == set(FACTORIES)


@pytest.mark.parametrize("name", sorted(FACTORIES))
def test_options_and_variables_are_documented(name, tmp_path, monkeypatch):
    monkeypatch.setenv("MDO_ASCENT_CACHE", str(tmp_path))
    p = om.Problem(name=f"t_conventions_{name}", reports=False)
    comp = p.model.add_subsystem("c", FACTORIES[name]())
    p.setup()
    p.final_setup()
    _check_options(name, comp, om.ExplicitComponent)
    metas = {**dict(comp.list_inputs(units=True, desc=True, val=False, out_stream=None)),
             **dict(comp.list_outputs(units=True, desc=True, val=False, out_stream=None))}
    for var, meta in metas.items():
        assert meta["desc"], f"{name} {var}: no desc"
        assert (meta["units"] is None) == (var in DIMENSIONLESS), f"{name} {var}: units {meta['units']}"


def test_ascent_ode_options_are_documented():
    _check_options("AscentODE", AscentODE(num_nodes=NN, reference_area=10.0), om.Group)
