"""Hostile input (issue #12, sec. 4): every class of bad file or option gives one line on stderr naming the
file and the key, exit 2, and nothing is started (no solve: a fake trajectory module fails the test if its
solve is called, nothing on stdout, no results directory)."""
import gzip
import os
import random
import re
import subprocess
import sys
import types
from pathlib import Path

import pytest

import mdo_ascent
from mdo_ascent.cli import main
from mdo_ascent.mission import MissionError, load_mission

ROOT = Path(__file__).resolve().parents[1]
DELTA3 = ROOT / "problems" / "delta3_gto.toml"
SEED = ROOT / "problems" / "seed_two_stage.toml"
REENTRY = ROOT / "problems" / "shuttle_reentry.toml"


def _without_optimizer_options(text):
    """A mission text without its ``[optimizer.options]`` table: the tests below write their own."""
    head, sep, tail = text.partition("\n[optimizer.options]\n")
    if not sep:
        return text
    rest = tail.find("\n[")
    return head + "\n" + (tail[rest + 1:] if rest >= 0 else "")


TEXT = _without_optimizer_options(DELTA3.read_text())


@pytest.fixture
def no_solve(monkeypatch):
    """A fake mdo_ascent.trajectory (and reentry) whose solve fails the test: nothing may start."""
    for name in ("trajectory", "reentry"):
        mod = types.ModuleType(f"mdo_ascent.{name}")
        mod.solve = lambda *a, **k: pytest.fail("the solve started on bad input")
        mod.build_problem = lambda *a, **k: pytest.fail("a problem was built on bad input")
        monkeypatch.setitem(sys.modules, f"mdo_ascent.{name}", mod)
        monkeypatch.setattr(mdo_ascent, name, mod, raising=False)


def refused(capsys, tmp_path, mission, *extra, command="run"):
    """Run the CLI on `mission`; assert exit 2, one error line, nothing started; return the line."""
    out = tmp_path / "out"
    argv = [command, str(mission), "--out", str(out), *extra]
    if command == "run":
        argv += ["--no-n2", "-q"]
    code = main(argv)
    cap = capsys.readouterr()
    lines = cap.err.splitlines()
    assert code == 2, cap.err
    assert len(lines) == 1 and lines[0].startswith("mdo-ascent: error: "), cap.err
    assert "Traceback" not in cap.err
    if command == "run":
        assert cap.out == ""                     # not even the "optimizer ..., segments" header line
    assert not out.exists() and not (tmp_path / "out.progress").exists()
    return lines[0]


def write(tmp_path, name, content):
    path = tmp_path / name
    (path.write_bytes if isinstance(content, bytes) else path.write_text)(content)
    return path


def with_options(text, options):
    return text + "\n[optimizer.options]\n" + options + "\n"


# ------------------------------------------------------------------------------------------------
# Bytes: not UTF-8, a BOM
# ------------------------------------------------------------------------------------------------

def _first_bad_byte(data):
    try:
        data.decode("utf-8")
    except UnicodeDecodeError as exc:
        return exc.start
    raise AssertionError("valid UTF-8")


RANDOM = bytes(random.Random(12).randrange(256) for _ in range(4096))
NOT_UTF8 = {
    "random": (RANDOM, f"byte 0x{RANDOM[_first_bad_byte(RANDOM)]:02x} at offset {_first_bad_byte(RANDOM)} "),
    "gzip": (gzip.compress(TEXT.encode()), "gzip-compressed"),
    "latin-1": (TEXT.replace('name = "', 'name = "Kourou \u00e9t\u00e9 ', 1).encode("latin-1"), "byte 0xe9"),
}


@pytest.mark.parametrize("kind", sorted(NOT_UTF8))
def test_not_utf8_one_line(tmp_path, capsys, no_solve, kind):
    data, needle = NOT_UTF8[kind]
    path = write(tmp_path, "m.toml", data)
    line = refused(capsys, tmp_path, path)
    assert str(path) in line and "not UTF-8 text" in line and needle in line, line


def test_latin1_names_the_line(tmp_path):
    data, _ = NOT_UTF8["latin-1"]
    line = data[:data.index(b"\xe9")].count(b"\n") + 1
    with pytest.raises(MissionError, match=rf"not UTF-8 text: byte 0xe9 at offset \d+ \(line {line}\)"):
        load_mission(write(tmp_path, "m.toml", data))


def test_utf8_bom_is_accepted(tmp_path):
    m = load_mission(write(tmp_path, "bom.toml", b"\xef\xbb\xbf" + TEXT.encode()))
    ref = load_mission(DELTA3)
    assert m.name == ref.name and m.vehicle.gross_mass == ref.vehicle.gross_mass
    assert m.phase_names == ref.phase_names


# ------------------------------------------------------------------------------------------------
# Nesting and huge numbers
# ------------------------------------------------------------------------------------------------

DEEP = {
    "arrays-unknown-key": "\n[extra]\nx = " + "[" * 5000 + "]" * 5000 + "\n",
    "tables-unknown-key": "\nextra = " + "{a = " * 5000 + "1" + "}" * 5000 + "\n",
    "arrays-in-options": "\n[optimizer.options]\nx = " + "[" * 5000 + "]" * 5000 + "\n",
    "tables-in-options": "\n[optimizer.options]\nx = " + "{a = " * 5000 + "1" + "}" * 5000 + "\n",
}


@pytest.mark.parametrize("kind", sorted(DEEP))
def test_5000_deep_nesting_one_line(tmp_path, capsys, no_solve, kind):
    if kind.startswith("tables-unknown"):           # a top-level key: before the first table
        path = write(tmp_path, "m.toml", DEEP[kind].lstrip() + TEXT)
    else:
        path = write(tmp_path, "m.toml", TEXT + DEEP[kind])
    line = refused(capsys, tmp_path, path)
    assert str(path) in line and "nested too deeply" in line, line
    expected_line = path.read_text().splitlines().index(next(
        ln for ln in path.read_text().splitlines() if ln.count("[") + ln.count("{") > 1000)) + 1
    assert f"line {expected_line}:" in line


def test_nesting_below_the_parser_limit_names_the_key(tmp_path, capsys, no_solve):
    path = write(tmp_path, "m.toml", TEXT + "\n[optimizer.options]\nx = " + "[" * 40 + "]" * 40 + "\n")
    line = refused(capsys, tmp_path, path)
    assert "optimizer.options.x[0][0]" in line and "nested more than 16 levels deep" in line, line


def test_401_digit_integer(tmp_path, capsys, no_solve):
    big = "9" * 401
    path = write(tmp_path, "m.toml", TEXT.replace("payload_kg = 4164.0", f"payload_kg = {big}"))
    line = refused(capsys, tmp_path, path)
    assert f"{path}: vehicle.payload_kg = 9999" in line and "expected a finite number" in line, line
    path = write(tmp_path, "m.toml", TEXT.replace("num_segments = 5", f"num_segments = {big}"))
    line = refused(capsys, tmp_path, path)
    assert "grid.num_segments = 9999" in line and "expected a number of segments per phase, in [1, 1000]" in line
    path = write(tmp_path, "m.toml", with_options(TEXT, f"tol = {big}"))
    line = refused(capsys, tmp_path, path)
    assert "optimizer.options.tol = 9999" in line and "finite" in line, line


def test_401_digit_integer_in_reentry_coefficients(tmp_path):
    text = REENTRY.read_text()
    text, n = re.subn(r"(?m)^cl_coeffs = \[[^\]]*\]", "cl_coeffs = [1, " + "7" * 401 + "]", text)
    assert n == 1
    with pytest.raises(MissionError, match=r"vehicle\.cl_coeffs = .*finite numbers"):
        load_mission(write(tmp_path, "r.toml", text))


# ------------------------------------------------------------------------------------------------
# Not a regular file, too large
# ------------------------------------------------------------------------------------------------

def _cli_subprocess(*args):
    """The CLI in a subprocess (a FIFO or a device must never hang or exhaust the test run)."""
    return subprocess.run([sys.executable, "-m", "mdo_ascent", *args], capture_output=True, text=True,
                          timeout=300, cwd=ROOT)


def test_fifo_is_refused_without_reading(tmp_path):
    fifo = tmp_path / "m.toml"
    os.mkfifo(fifo)
    res = _cli_subprocess("run", str(fifo), "--out", str(tmp_path / "out"))
    assert res.returncode == 2, res.stderr
    assert res.stderr.splitlines() == [f"mdo-ascent: error: {fifo}: a FIFO (named pipe), not a mission file; "
                                       "expected a regular TOML file"]
    assert res.stdout == "" and not (tmp_path / "out").exists()


def test_dev_zero_is_refused(tmp_path):
    res = _cli_subprocess("run", "/dev/zero", "--out", str(tmp_path / "out"))
    assert res.returncode == 2, res.stderr
    assert res.stderr.splitlines() == ["mdo-ascent: error: /dev/zero: a device, not a mission file; expected a "
                                       "regular TOML file"]


def test_directory_and_oversized_file(tmp_path, capsys, no_solve):
    d = tmp_path / "dir.toml"
    d.mkdir()
    assert "dir.toml: a directory, not a mission file" in refused(capsys, tmp_path, d)
    big = write(tmp_path, "big.toml", TEXT + "#" * (5 * 2 ** 20) + "\n")
    line = refused(capsys, tmp_path, big)
    assert f"{big}: " in line and "larger than a mission file may be (4 MiB)" in line, line


def test_loader_bug_never_prints_a_traceback(tmp_path, capsys, no_solve, monkeypatch):
    from mdo_ascent import mission as mission_mod

    def broken(path):
        raise KeyError("something the loader did not foresee")
    monkeypatch.setattr(mission_mod, "load_mission", broken)
    line = refused(capsys, tmp_path, DELTA3)
    assert f"{DELTA3}: cannot read the mission file (KeyError:" in line


# ------------------------------------------------------------------------------------------------
# Data files named by the mission
# ------------------------------------------------------------------------------------------------

DATA = {
    "garbage": "this is not a table\n\x01\x02\n",
    "binary": b"\x1f\x8b\x08\x00garbage\xff\xfe\n",
    "empty": "",
    "directory": None,
    "short": "altitude_km,speed_m_s,direction_deg\n0,5,270\n",
    "nan": "altitude_km,speed_m_s,direction_deg\n0,5,270\n1,nan,270\n2,5,270\n3,5,270\n",
}
DATA_NEEDLES = {"garbage": ":1: header must be", "binary": ":1: not UTF-8 text", "empty": ": empty file",
                "directory": "is a directory", "short": "at least 4 samples", "nan": ":3: non-finite value"}


def _data(tmp_path, kind):
    path = tmp_path / "data.csv"
    if DATA[kind] is None:
        path.mkdir()
    else:
        write(tmp_path, "data.csv", DATA[kind])
    return path


@pytest.mark.parametrize("kind", sorted(DATA))
def test_bad_wind_file_refused_at_load(tmp_path, capsys, no_solve, kind):
    data = _data(tmp_path, kind)
    path = write(tmp_path, "m.toml", TEXT + '\n[wind]\nfile = "data.csv"\n')
    line = refused(capsys, tmp_path, path)
    assert f"{path}: wind.file = 'data.csv': expected a wind sounding CSV" in line, line
    assert str(data) in line and DATA_NEEDLES[kind] in line, line


@pytest.mark.parametrize("kind", ["garbage", "binary", "empty", "directory"])
def test_bad_aero_file_refused_at_load(tmp_path, capsys, no_solve, kind):
    data = _data(tmp_path, kind)
    path = write(tmp_path, "m.toml", TEXT + '\n[surrogates.aero]\nsource = "file"\nfile = "data.csv"\n')
    line = refused(capsys, tmp_path, path)
    assert f"{path}: surrogates.aero.file = 'data.csv': expected an aero table CSV" in line, line
    assert str(data) in line and DATA_NEEDLES[kind] in line, line


def test_good_aero_file_loads(tmp_path):
    write(tmp_path, "aero.csv", "mach,alpha_deg,CD,CL\n0.5,0,0.3,0\n1.5,5,0.5,0.2\n2.5,10,0.4,0.4\n")
    m = load_mission(write(tmp_path, "m.toml", TEXT + '\n[surrogates.aero]\nsource = "file"\nfile = "aero.csv"\n'))
    assert m.surrogates.aero.file == str(tmp_path / "aero.csv")


# ------------------------------------------------------------------------------------------------
# IPOPT options
# ------------------------------------------------------------------------------------------------

OPTIONS = [
    ("max_itr = 50", "optimizer.options.max_itr: not an IPOPT option (did you mean 'max_iter'?)"),
    ('mu_strategy = "fast"', "optimizer.options.mu_strategy = 'fast': expected one of 'monotone', 'adaptive'"),
    ("max_iter = 2.5", "optimizer.options.max_iter = 2.5: expected an integer"),
    ("print_level = 99", "optimizer.options.print_level = 99: expected an integer in [0, 12]"),
    ("tol = -1.0", "optimizer.options.tol = -1.0: expected a number > 0"),
    ('tol = "1e-8"', "optimizer.options.tol = '1e-8': expected a number > 0"),
    ("sb = true", "optimizer.options.sb = True: expected a string or a number (IPOPT has no boolean options"),
    ('sb = "maybe"', "optimizer.options.sb = 'maybe': IPOPT refuses this value"),
    ("honor_original_bounds = true", "optimizer.options.honor_original_bounds = True: expected a string: "
                                     "one of 'yes', 'no'"),
    ('linear_solver = "ma27"', "optimizer.options.linear_solver = 'ma27': IPOPT cannot start with it ("),
    ('hessian = "exact"', "optimizer.options.hessian = 'exact': expected one of 'limited-memory', 'fd-colored'"),
    ("".join(f"unknown_{k} = {k}\n" for k in range(50000)), "optimizer.options: 50000 settings; at most 1000"),
]


@pytest.mark.parametrize("options, message", OPTIONS, ids=[o[:20] for o, _ in OPTIONS])
def test_bad_ipopt_option_refused_at_load(tmp_path, capsys, no_solve, options, message):
    path = write(tmp_path, "m.toml", with_options(TEXT, options))
    line = refused(capsys, tmp_path, path)
    assert line.startswith(f"mdo-ascent: error: {path}: {message}"), line


def test_ipopt_options_accepted_and_converted(tmp_path):
    """An int for a real option becomes a float (IPOPT would refuse 1), string settings take IPOPT's case,
    undocumented options IPOPT accepts (sb) pass, and so does the driver's own `hessian`."""
    m = load_mission(write(tmp_path, "m.toml", with_options(
        TEXT, 'constr_viol_tol = 1\nmu_strategy = "Adaptive"\nsb = "yes"\nmax_iter = 40\nhessian = "fd-colored"\n'
              'linear_solver = "mumps"')))
    opts = m.optimizer.options
    assert opts["constr_viol_tol"] == 1.0 and isinstance(opts["constr_viol_tol"], float)
    assert opts["mu_strategy"] == "adaptive" and opts["sb"] == "yes" and opts["hessian"] == "fd-colored"
    assert opts["max_iter"] == 40 and isinstance(opts["max_iter"], int)


def test_other_optimizers_options_pass_until_ipopt_is_chosen(tmp_path, capsys, no_solve):
    text = TEXT.replace('name = "ipopt"', 'name = "slsqp"')
    path = write(tmp_path, "m.toml", with_options(text, "max_itr = 50"))
    assert load_mission(path).optimizer.options == {"max_itr": 50}
    line = refused(capsys, tmp_path, path, "--optimizer", "ipopt")
    assert f"{path}: optimizer.options.max_itr: not an IPOPT option" in line, line


def test_ipopt_option_table_from_the_library():
    from mdo_ascent.ipopt_options import option_table
    t = option_table()
    assert len(t) > 200
    assert (t["tol"].kind, t["tol"].lo, t["tol"].lo_open) == ("real", 0.0, True)
    assert (t["print_level"].kind, t["print_level"].lo, t["print_level"].hi) == ("integer", 0.0, 12.0)
    assert t["mu_strategy"].values == ("monotone", "adaptive")


def test_driver_opt_settings_checked_before_the_model_runs():
    import openmdao.api as om
    from mdo_ascent.drivers import IpoptDriver
    runs = []

    class Counted(om.ExplicitComponent):
        def setup(self):
            self.add_input("x", 1.0)
            self.add_output("f", 1.0)
            self.declare_partials("f", "x")

        def compute(self, inputs, outputs):
            runs.append(1)
            outputs["f"] = (inputs["x"] - 3.0) ** 2

        def compute_partials(self, inputs, partials):
            partials["f", "x"] = 2.0 * (inputs["x"] - 3.0)

    p = om.Problem(reports=False)
    p.model.add_subsystem("c", Counted(), promotes=["*"])
    p.model.add_design_var("x", lower=-10.0, upper=10.0)
    p.model.add_objective("f")
    p.driver = IpoptDriver(print_results=False)
    p.driver.opt_settings["mu_stratgy"] = "adaptive"
    p.setup()
    with pytest.raises(ValueError, match=r"^IpoptDriver: opt_settings\.mu_stratgy: not an IPOPT option "
                                         r"\(did you mean 'mu_strategy'\?\)"):
        p.run_driver()
    assert runs == []
    del p.driver.opt_settings["mu_stratgy"]
    p.driver.opt_settings["tol"] = 1                  # an int for a real option: converted, the solve runs
    p.run_driver()
    assert p.driver.ipopt_status == 0 and abs(p.get_val("x")[0] - 3.0) < 1e-6


# ------------------------------------------------------------------------------------------------
# Grid, levels, segments
# ------------------------------------------------------------------------------------------------

def test_refine_capped_as_num_segments(tmp_path, capsys, no_solve):
    path = write(tmp_path, "m.toml", TEXT.replace("order = 3 ", "refine = [10, 1000000]\norder = 3 ", 1))
    line = refused(capsys, tmp_path, path)
    assert f"{path}: grid.refine[1] = 1000000: expected a number of segments, in [1, 1000]" in line, line
    path = write(tmp_path, "m.toml", TEXT.replace("order = 3 ", f"refine = {[5] * 11}\norder = 3 ", 1))
    assert "grid.refine = [5, 5" in refused(capsys, tmp_path, path)


def test_levels_without_a_ladder(tmp_path, capsys, no_solve):
    line = refused(capsys, tmp_path, DELTA3, "--levels", "3")
    assert f"{DELTA3}: --levels 3: the mission has no [[ladder]] levels" in line, line


@pytest.mark.parametrize("command", ["run", "launch-window"])
def test_segments_capped(tmp_path, capsys, no_solve, command):
    extra = ["--soundings", str(ROOT / "problems" / "data" / "soundings")] if command == "launch-window" else []
    line = refused(capsys, tmp_path, SEED, "--segments", "1000000", *extra, command=command)
    assert "--segments 1000000: expected a number of segments per phase in [1, 1000]" in line, line


# ------------------------------------------------------------------------------------------------
# Inclination below the launch latitude
# ------------------------------------------------------------------------------------------------

def test_inclination_below_latitude_refused(tmp_path, capsys, no_solve):
    path = write(tmp_path, "m.toml", TEXT.replace("i_deg = 28.5", "i_deg = 10.0"))
    line = refused(capsys, tmp_path, path)
    assert f"{path}: target.i_deg = 10.0: expected an inclination in [28.5, 151.5] deg" in line, line
    assert "launch.latitude_deg = 28.5" in line


@pytest.mark.parametrize("lat, inc, ok", [(28.5, 28.5, True), (-28.5, 28.5, True), (28.5, 151.5, True),
                                          (28.5, 151.6, False), (-39.0, 38.9, False), (0.0, 0.0, True)])
def test_reachable_inclinations(tmp_path, lat, inc, ok):
    text = TEXT.replace("i_deg = 28.5", f"i_deg = {inc}").replace("latitude_deg = 28.5", f"latitude_deg = {lat}")
    path = write(tmp_path, "m.toml", text)
    if ok:
        assert load_mission(path).target.i == pytest.approx(inc * 3.141592653589793 / 180.0)
    else:
        with pytest.raises(MissionError, match=r"target\.i_deg .*a direct ascent"):
            load_mission(path)


def test_shipped_problems_still_load():
    for path in sorted((ROOT / "problems").glob("*.toml")):
        m = load_mission(path)
        assert m.name


# ------------------------------------------------------------------------------------------------
# launch-window: a bad sounding
# ------------------------------------------------------------------------------------------------

def test_bad_sounding_one_line(tmp_path, capsys, no_solve):
    d = tmp_path / "soundings"
    d.mkdir()
    good = (ROOT / "problems" / "data" / "soundings")
    first = sorted(good.glob("*.csv"))[0]
    (d / "a_good.csv").write_text(first.read_text())
    (d / "b_bad.csv").write_text("altitude_km,speed_m_s,direction_deg\n0,5,270\n1,x,270\n")
    line = refused(capsys, tmp_path, SEED, "--soundings", str(d), command="launch-window")
    assert line == f"mdo-ascent: error: bad sounding file: {d / 'b_bad.csv'}:3: non-numeric value in 1,x,270"
    (d / "c_bad.csv").write_bytes(b"\xff\xfe garbage")
    line = refused(capsys, tmp_path, SEED, "--soundings", str(d), command="launch-window")
    assert line.startswith("mdo-ascent: error: 2 bad sounding files: ") and "c_bad.csv:1: not UTF-8" in line


def test_oversized_sounding(tmp_path, capsys, no_solve, monkeypatch):
    from mdo_ascent import mission as mission_mod
    monkeypatch.setattr(mission_mod, "MAX_DATA_BYTES", 1000)
    d = tmp_path / "soundings"
    d.mkdir()
    (d / "big.csv").write_text("altitude_km,speed_m_s,direction_deg\n" + "# padding\n" * 200)
    line = refused(capsys, tmp_path, SEED, "--soundings", str(d), command="launch-window")
    assert line.startswith(f"mdo-ascent: error: bad sounding file: {d / 'big.csv'}: ") and "larger than" in line


def test_without_the_documentation_ipopt_itself_judges(monkeypatch):
    """An IPOPT that writes no option documentation: every setting is tried on IPOPT (nothing wrongly refused)."""
    from mdo_ascent import ipopt_options as I
    monkeypatch.setattr(I, "option_table", lambda: {})
    assert I.check_ipopt_options({"tol": 1e-3, "sb": "yes", "mu_strategy": "adaptive"}, "x") == {
        "tol": 1e-3, "sb": "yes", "mu_strategy": "adaptive"}
    with pytest.raises(I.IpoptOptionError, match=r"^x\.max_itr: not an IPOPT option"):
        I.check_ipopt_options({"max_itr": 1}, "x")
    with pytest.raises(I.IpoptOptionError, match=r"^x\.mu_strategy = 'x': IPOPT refuses this value"):
        I.check_ipopt_options({"mu_strategy": "x"}, "x")
