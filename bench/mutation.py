"""Mutation benchmark: how many bugs planted in the components and the ODE assembly the default tests catch.

    python bench/mutation.py [--sample 100] [--seed 20261217] [--max-children 1] [--keep DIR]

Runs mutmut 3 (``pip install -e '.[bench]'``; a benchmark tool, not a package dependency) on a throw-away
copy of the tracked files (``git ls-files``), so the working tree is never edited, not even on Ctrl-C:

1. mutmut generates every mutant of ``mdo_ascent/components/*.py`` and ``mdo_ascent/odes.py`` (operators,
   comparisons, numbers, strings, keyword arguments, ... inside functions: mutmut 3 does not mutate module-level
   statements) and records, by running the test selection once, which tests reach each mutated function;
2. a random sample of ``--sample`` mutants (``random.Random(seed)`` over the sorted names) is run, each
   against the tests that reach it (pytest ``-x -q``, default-suite markers, i.e. no slow tests), taken
   from ``tests/components`` and ``tests/test_odes.py``;
3. the kill rate is printed, with the diff of every survivor.

mutmut itself checks that the clean selection passes and that a forced failure is seen before it trusts a
result. Figures, survivors and which of them are equivalent (no behavioural change): docs/testing.md.
"""
from __future__ import annotations

import argparse
import json
import random
import shutil
import subprocess
import sys
import tempfile
from collections import Counter
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
MUTATE = ["mdo_ascent/components/*.py", "mdo_ascent/odes.py"]
TESTS = ["tests/components", "tests/test_odes.py"]
_NO_SUCH_MUTANT = "mdo_ascent.__generate_only__"

SETUP_CFG = """[mutmut]
source_paths=mdo_ascent
only_mutate=
{mutate}
pytest_add_cli_args_test_selection=
{tests}
also_copy=
    problems
pytest_add_cli_args=
    -p
    no:cacheprovider
"""


def _mutmut():
    exe = Path(sys.executable).with_name("mutmut")
    if not exe.exists():
        sys.exit("bench/mutation.py: mutmut not found next to this Python; pip install -e '.[bench]'")
    return str(exe)


def _copy_tracked(dest: Path):
    files = subprocess.run(["git", "ls-files", "-z"], cwd=ROOT, check=True, capture_output=True).stdout
    for rel in files.decode().split("\0"):
        if rel and not rel.startswith("docs/figures/"):
            target = dest / rel
            target.parent.mkdir(parents=True, exist_ok=True)
            shutil.copy2(ROOT / rel, target)


def _all_mutants(work: Path):
    """{name: exit code or None} over every generated mutant (mutmut's .meta files)."""
    out = {}
    for meta in sorted((work / "mutants").rglob("*.py.meta")):
        out.update(json.loads(meta.read_text())["exit_code_by_key"])
    return out


def _status(code):
    from mutmut.stats import status_by_exit_code
    return status_by_exit_code[code]


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sample", type=int, default=100, help="number of mutants drawn (default 100)")
    ap.add_argument("--seed", type=int, default=20261217, help="seed of the draw (default 20261217)")
    ap.add_argument("--max-children", type=int, default=1, help="parallel mutmut workers (default 1)")
    ap.add_argument("--keep", metavar="DIR", help="work in DIR and keep it (default: a temporary folder)")
    args = ap.parse_args(argv)
    mutmut = _mutmut()

    work = Path(args.keep).resolve() if args.keep else Path(tempfile.mkdtemp(prefix="mdo_ascent_mutation_"))
    work.mkdir(parents=True, exist_ok=True)
    try:
        if not (work / "mutants").exists():
            _copy_tracked(work)
        indent = lambda items: "\n".join(f"    {x}" for x in items)  # noqa: E731
        (work / "setup.cfg").write_text(SETUP_CFG.format(mutate=indent(MUTATE), tests=indent(TESTS)))
        if not any((work / "mutants").rglob("*.py.meta")) or not (work / "mutants" / "mutmut-stats.json").exists():
            # generate every mutant and the test-to-function map; the filter matches nothing on purpose
            gen = subprocess.run([mutmut, "run", "--max-children", str(args.max_children), _NO_SUCH_MUTANT],
                                 cwd=work, capture_output=True, text=True)
            if "nothing matches" not in gen.stdout + gen.stderr:
                sys.stdout.write(gen.stdout[-4000:] + gen.stderr[-4000:])
                sys.exit("bench/mutation.py: mutant generation failed")
        population = sorted(_all_mutants(work))
        sample = random.Random(args.seed).sample(population, min(args.sample, len(population)))
        print(f"{len(population)} mutants of {', '.join(MUTATE)}; sample of {len(sample)}, seed {args.seed}; "
              f"tests: {' '.join(TESTS)} (default markers)", flush=True)
        run = subprocess.run([mutmut, "run", "--max-children", str(args.max_children), *sample], cwd=work,
                             capture_output=True, text=True)
        codes = _all_mutants(work)
        status = {name: _status(codes[name]) for name in sample}
        if run.returncode != 0 or "not checked" in status.values():
            sys.stdout.write(run.stdout[-4000:] + run.stderr[-4000:])
            sys.exit("bench/mutation.py: the mutmut run did not check every mutant")
        counts = Counter(status.values())
        killed = counts["killed"] + counts["timeout"]
        print("status: " + ", ".join(f"{k} {v}" for k, v in sorted(counts.items())))
        print(f"kill rate: {killed}/{len(sample)} = {100.0 * killed / len(sample):.1f} % "
              f"(timeouts counted as killed: {counts['timeout']})")
        for name in sorted(n for n, s in status.items() if s not in ("killed", "timeout")):
            diff = subprocess.run([mutmut, "show", name], cwd=work, capture_output=True, text=True).stdout
            body = [ln for ln in diff.splitlines() if ln.startswith(("+", "-")) and not ln.startswith(("+++", "---"))]
            print(f"\n{status[name]}: {name}\n" + "\n".join("    " + ln for ln in body))
    finally:
        if not args.keep:
            shutil.rmtree(work, ignore_errors=True)


if __name__ == "__main__":
    main()
