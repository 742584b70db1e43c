"""report.html: self-contained, every figure embedded; rendered in headless Chromium (Debian's package)."""
import json
import os
import re
import shutil
import subprocess
import sys
import tempfile

import pytest

from mdo_ascent import constraint_report as CR
from mdo_ascent import flight, results
from mdo_ascent.report import REPORT

from .test_constraint_report import _seed_like

CHROMIUM = shutil.which("chromium") or shutil.which("chromium-browser")
#: virtual time Chromium gives the page before dumping its DOM, ms
VIRTUAL_TIME_MS = 10000


def _run():
    m, sol = _seed_like()
    ts = sol.timeseries
    ts.update(flight.flight_quantities(ts, m.planet, m.launch))
    sol.extra["constraints"] = CR.constraint_table(m, ts, sol.terminal)
    sol.extra["events"] = flight.events(m, ts, sol.phases)
    sol.extra["dropped_stages"] = [{"name": "stage1", "t_separation_s": 100.0, "mass_kg": 2e4,
                                    "impact_lat_deg": 1.0, "impact_lon_deg": 2.0, "downrange_km": 300.0,
                                    "t_impact_s": 400.0}]
    return m, sol


@pytest.fixture(scope="module")
def report_dir(tmp_path_factory):
    m, sol = _run()
    return results.write_results(sol, tmp_path_factory.mktemp("rep") / "run", mission=m), m


def test_report_is_self_contained_and_embeds_every_figure(report_dir):
    out, m = report_dir
    page = (out / REPORT).read_text(encoding="utf-8")
    s = results.read_summary(out)
    assert s["files"]["report"] == REPORT
    imgs = re.findall(r'<img alt="[^"]*" src="data:image/png;base64,', page)
    assert len(imgs) == len(s["files"]["plots"]) == len(list((out / "plots").glob("*.png")))
    assert not re.search(r'(src|href)="(?!data:)', page)                  # nothing fetched
    assert "q*alpha" in page and "separation: stage2" not in page and "insertion" in page
    assert m.name in page and "[[phases]]" in page                          # the mission file echoed
    assert "dymos" in page and "openmdao" in page                           # versions
    marker = (out / ".mdo-ascent-result").read_text()
    assert REPORT in marker


@pytest.mark.skipif(CHROMIUM is None and not os.environ.get("CI"),
                    reason="chromium not installed (apt-get install chromium); under CI=true this fails instead")
def test_report_renders_in_headless_chromium(report_dir):
    assert CHROMIUM is not None, "chromium not found: .ci/run installs Debian's chromium package"
    out, _ = report_dir
    with tempfile.TemporaryDirectory() as profile:
        res = subprocess.run([CHROMIUM, "--headless", "--no-sandbox", "--disable-gpu",
                              "--disable-background-networking", "--disable-component-update", "--disable-sync",
                              "--no-first-run", f"--user-data-dir={profile}",
                              f"--virtual-time-budget={VIRTUAL_TIME_MS}", "--dump-dom",
                              (out / REPORT).resolve().as_uri()],
                             capture_output=True, text=True, timeout=120)
    assert res.returncode == 0, res.stderr[-2000:]
    body = re.search(r"<body([^>]*)>", res.stdout).group(1)
    n = int(re.search(r'data-figures="(\d+)"', body).group(1))
    loaded = int(re.search(r'data-figures-loaded="(\d+)"', body).group(1))
    assert n == len(list((out / "plots").glob("*.png"))) and loaded == n
    assert "data-errors" not in body


def test_versions_read_without_importing_the_packages():
    """`report.versions` names matplotlib's version without importing it (a command whose figures another process
    drew never imports matplotlib), and it is the version the package itself gives."""
    code = ("import json, sys\nfrom mdo_ascent.report import versions\nv = versions()\n"
            "before = 'matplotlib' in sys.modules\nimport matplotlib\n"
            "print(json.dumps([before, v['matplotlib'] == matplotlib.__version__, v == versions()]))")
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert json.loads(proc.stdout.strip().splitlines()[-1]) == [False, True, True], proc.stderr[-2000:]
