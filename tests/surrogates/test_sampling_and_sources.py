import numpy as np
import pytest
from numpy.testing import assert_allclose

from mdo_ascent import constants as C
from mdo_ascent.components.aero import seed_cd, seed_cl
from mdo_ascent.surrogates.aero_data import AnalyticAeroSource, CallableAeroSource, TableAeroSource
from mdo_ascent.surrogates.sampling import AERO_BOUNDS, lhs_samples


def test_lhs_default_is_the_seed_design_and_reproducible():
    x = lhs_samples()
    assert x.shape == (50, 2)
    assert np.array_equal(x, lhs_samples(seed=0))
    assert not np.array_equal(x, lhs_samples(seed=1))
    lo, hi = np.array(AERO_BOUNDS).T
    assert np.all(x >= lo) and np.all(x <= hi)
    assert hi[1] == pytest.approx(10.0 * C.DEG)
    # Latin hypercube: exactly one point in each of the 50 strata of every dimension
    for k in range(2):
        strata = np.floor((x[:, k] - lo[k]) / (hi[k] - lo[k]) * 50).astype(int)
        assert sorted(strata) == list(range(50))


@pytest.mark.parametrize("kw", [dict(n=1), dict(n=2.5), dict(bounds=((0, 1), (2, 1))),
                                dict(criterion="best"), dict(bounds=[1, 2, 3])])
def test_lhs_bad_options(kw):
    with pytest.raises(ValueError):
        lhs_samples(**kw)


def test_analytic_source_counts_and_logs():
    src = AnalyticAeroSource()
    m, a = np.array([0.5, 1.2, 2.0]), np.radians([1.0, 5.0, 9.0])
    cd, cl = src.evaluate(m, a)
    assert_allclose(cd, seed_cd(m, a), rtol=1e-15)
    assert_allclose(cl, seed_cl(m, a), rtol=1e-15)
    src.evaluate(0.8, 0.1)
    assert src.n_evaluations == 4 and len(src.log) == 2
    s = src.samples()
    assert_allclose(s["mach"], [0.5, 1.2, 2.0, 0.8])
    assert_allclose(s["CL"][-1], seed_cl(0.8, 0.1))


def test_callable_source():
    src = CallableAeroSource(lambda m, a: (0.3 + 0 * m, 2.0 * a))
    cd, cl = src.evaluate([1.0, 2.0], [0.1, 0.2])
    assert_allclose(cd, 0.3)
    assert_allclose(cl, [0.2, 0.4])
    assert src.n_evaluations == 2
    with pytest.raises(ValueError, match="callable"):
        CallableAeroSource(3.0)
    with pytest.raises(ValueError, match="non-finite"):
        CallableAeroSource(lambda m, a: (np.nan * m, a)).evaluate([1.0], [0.1])


def _write(tmp_path, text, name="aero.csv"):
    p = tmp_path / name
    p.write_text(text)
    return p


def test_table_source_exact_and_grid(tmp_path):
    rows = ["# a 3 x 2 grid", "mach,alpha_deg,CD,CL"]
    for m in (0.5, 1.0, 2.0):
        for a in (0.0, 10.0):
            rows.append(f"{m},{a},{seed_cd(m, np.radians(a)):.12g},{seed_cl(m, np.radians(a)):.12g}")
    path = _write(tmp_path, "\n".join(rows) + "\n")
    t = TableAeroSource(path)
    cd, cl = t.evaluate([1.0, 2.0], np.radians([10.0, 0.0]))
    assert_allclose(cd, seed_cd(np.array([1.0, 2.0]), np.radians([10.0, 0.0])), rtol=1e-10)
    assert t.points().shape == (6, 2) and t.n_evaluations == 2
    with pytest.raises(ValueError, match="not tabulated"):
        t.evaluate([1.5], [0.0])
    g = TableAeroSource(path, mode="grid")
    cd_mid, _ = g.evaluate([0.75], [np.radians(5.0)])          # bilinear: mean of the 4 corners
    corners = seed_cd(np.array([0.5, 0.5, 1.0, 1.0]), np.radians([0.0, 10.0, 0.0, 10.0]))
    assert_allclose(cd_mid, corners.mean(), rtol=1e-10)
    with pytest.raises(ValueError, match="outside"):
        g.evaluate([2.5], [0.0])


@pytest.mark.parametrize("text, match", [
    ("mach,alpha,CD,CL\n1,2,3,4\n", r"aero.csv:1: header"),
    ("mach,alpha_deg,CD,CL\n1,2,3\n", r"aero.csv:2: expected 4 columns"),
    ("mach,alpha_deg,CD,CL\n\n1,2,x,4\n", r"aero.csv:3: non-numeric"),
    ("mach,alpha_deg,CD,CL\n1,2,nan,4\n", r"aero.csv:2: non-finite"),
    ("mach,alpha_deg,CD,CL\n-1,2,3,4\n", r"aero.csv:2: negative Mach"),
    ("", r"aero.csv: empty file"),
    ("mach,alpha_deg,CD,CL\n1,2,3,4\n1,2,3,4\n", r"duplicate"),
])
def test_table_source_bad_files(tmp_path, text, match):
    with pytest.raises(ValueError, match=match):
        TableAeroSource(_write(tmp_path, text))


def test_table_source_grid_needs_a_grid(tmp_path):
    path = _write(tmp_path, "mach,alpha_deg,CD,CL\n1,0,0.3,0\n2,0,0.4,0\n1,5,0.3,0.1\n")
    with pytest.raises(ValueError, match="full regular"):
        TableAeroSource(path, mode="grid")
    with pytest.raises(ValueError, match="option 'mode'"):
        TableAeroSource(path, mode="nearest")


def test_cached_source_answers_known_points_from_the_file(tmp_path):
    """CachedAeroSource: points of the file are not evaluated again (to the table tolerance), the others
    go to the inner source; unused() lists the file's rows nobody asked for; the checkpoint text puts them
    after the new surrogate's samples."""
    from mdo_ascent.checkpoint import aero_samples_text
    from mdo_ascent.surrogates import AeroSurrogate, CachedAeroSource, read_aero_csv

    exact = AnalyticAeroSource()
    old = AeroSurrogate.from_source(exact, n=10, tune=False, n_start=1)        # the failed run: 10 LHS
    old.sample(exact, np.array([4.0, 6.0]), np.radians([12.0, 3.0]))          # + 2 EIF samples
    path = tmp_path / "aero_samples.csv"
    path.write_text(aero_samples_text(old, 10))
    inner = AnalyticAeroSource()
    src = CachedAeroSource(inner, path)
    new = AeroSurrogate.from_source(src, n=10, tune=False, n_start=1)         # the rerun: same LHS
    assert inner.n_evaluations == 0 and src.n_cached == 10
    assert np.array_equal(new.y["CD"], old.y["CD"][:10])                      # from the file, bit for bit
    m, a = np.array([4.0 * (1 + 1e-12), 2.5]), np.radians([12.0, 5.0])      # one known, one new point
    cd, cl = src.evaluate(m, a)
    assert inner.n_evaluations == 1 and src.n_cached == 11 and src.n_evaluations == 12
    assert cd[0] == old.y["CD"][10]
    assert_allclose(cd[1], seed_cd(m[1:], a[1:])[0], rtol=1e-12)
    assert_allclose(cl, seed_cl(m, a), rtol=1e-9)
    um, ua, ucd, ucl = src.unused()
    assert um.size == 1 and um[0] == pytest.approx(6.0) and ua[0] == pytest.approx(np.radians(3.0))
    text = aero_samples_text(new, 10, extra=src.unused())
    assert "# rows 11-11: samples of an earlier run not used yet (--resume)" in text
    path2 = tmp_path / "merged.csv"
    path2.write_text(text)
    assert read_aero_csv(path2)[0].size == 11
