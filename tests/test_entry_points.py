"""Codes of other packages, registered through the entry-point group `scarab.codes`: the
README's minimal package (the native solver under the name `mycode`), installed for real
with pip into a folder put on PYTHONPATH, runs in `scarab compare` beside the native solver
and agrees with it; its broken entry points are set aside with their reason, naming the
distribution and entry point, and leave the other codes working."""

import json
import re
import shutil
import subprocess
import sys
from importlib.metadata import EntryPoint
from pathlib import Path

import pytest

from conftest import case_path
from scarab.adapters.registry import Registry
from scarab.codenames import GROUP

README = Path(__file__).resolve().parent.parent / "README.md"
SCARAB = Path(sys.executable).with_name("scarab")
DISTRIBUTION = "scarab-mycode"
BROKEN = {  # entry point -> what the warning about it says
    "brokencode = scarab_mycode_missing:CODE": "cannot be loaded (ModuleNotFoundError",
    "notacode = scarab_mycode:MyAdapter": "gives a type, not a scarab.adapters.Code",
    "yade = scarab_mycode:CODE": "is already registered by entry point 'yade = scarab.adapters.registry:YADE'",
}


def _readme_block(first_line):
    """The README's fenced code block that begins with `first_line`."""
    blocks = re.findall(r"```\w+\n(.*?)```", README.read_text(), re.S)
    return next(block for block in blocks if block.startswith(first_line + "\n"))


@pytest.fixture(scope="module")
def installed(tmp_path_factory):
    """The README's package, with the BROKEN entry points added, pip-installed (no network, no
    dependencies) into a target folder; the environment that puts it on the path. The folder
    is removed afterwards: nothing is installed into the test's environment itself."""
    root = tmp_path_factory.mktemp("third_party")
    package, target = root / "package", root / "site"
    package.mkdir()
    pyproject = _readme_block("# pyproject.toml")
    entry = 'mycode = "scarab_mycode:CODE"\n'
    assert entry in pyproject
    extra = "".join(f'{name} = "{value}"\n' for name, value in (line.split(" = ") for line in BROKEN))
    (package / "pyproject.toml").write_text(pyproject.replace(entry, entry + extra))
    (package / "scarab_mycode.py").write_text(_readme_block("# scarab_mycode.py"))
    pip = subprocess.run([sys.executable, "-m", "pip", "install", "--quiet", "--no-index", "--no-deps",
                          "--no-build-isolation", "--target", str(target), str(package)], capture_output=True, text=True)
    assert pip.returncode == 0, f"pip could not install the package (the [test] extra's setuptools?): {pip.stderr}"
    assert list(target.glob("scarab_mycode-*.dist-info/entry_points.txt"))
    yield {"PYTHONPATH": str(target), "PATH": str(SCARAB.parent)}
    shutil.rmtree(root)


def _scarab(env, *args):
    return subprocess.run([str(SCARAB), *map(str, args)], capture_output=True, text=True, env=env)


def _warned(stderr):
    """Every warning line is about one of the BROKEN entry points, each named with its reason."""
    warnings = [line for line in stderr.splitlines() if line.startswith("scarab: warning: ")]
    assert len(warnings) == len(BROKEN), stderr
    for point, reason in BROKEN.items():
        line = next(w for w in warnings if f"entry point '{point}'" in w)
        assert f"of distribution {DISTRIBUTION}" in line and reason in line, line
    assert "Traceback" not in stderr


def test_a_third_party_code_runs_in_compare_and_agrees(installed, tmp_path):
    case = tmp_path / "head_on.toml"  # its own tolerances apply to it alone
    case.write_text(case_path("head_on_undamped").read_text() + "\n[tolerances.mycode]\ntrace = 3e-14\n")
    (tmp_path / "baselines").mkdir()  # the native solver's baseline, none of mycode's
    shutil.copy(case_path("head_on_undamped").parent / "baselines" / "head_on_undamped.json", tmp_path / "baselines")
    done = _scarab(installed, "compare", case, "--codes", "scarab,mycode", "--out", tmp_path / "out", "--no-sweep")
    assert done.returncode == 0, done.stdout + done.stderr
    _warned(done.stderr)
    report = json.loads((tmp_path / "out" / "report.json").read_text())
    assert [(run["code"], run["status"]) for run in report["runs"]] == [("scarab", "ran"), ("mycode", "ran")]
    mine = {c["name"]: c for c in report["checks"] if c["code"] == "mycode"}
    trace = mine["traced positions vs scarab (max, m)"]
    assert trace["measured"] == 0.0 and trace["tolerance"] == 3e-14 and trace["status"] == "pass"
    assert all(c["status"] in ("pass", "skipped") for c in mine.values())
    assert mine["positions vs baseline (max, m)"]["status"] == "skipped"  # no baseline of its own
    assert "mycode" in (tmp_path / "out" / "report.html").read_text()
    assert (tmp_path / "out" / "mycode" / "positions.csv").read_bytes() == \
        (tmp_path / "out" / "scarab" / "positions.csv").read_bytes()
    assert re.search(r"^mycode,.*pass", (tmp_path / "out" / "report_checks.csv").read_text(), re.M)


def test_a_broken_entry_point_is_an_error_only_where_it_is_asked_for(installed, tmp_path):
    case = case_path("head_on_undamped")
    done = _scarab(installed, "run", case, "--code", "brokencode", "--out", tmp_path / "run")
    errors = [line for line in done.stderr.splitlines() if line.startswith("scarab: error: ")]
    assert done.returncode == 2 and len(errors) == 1, done.stderr
    assert f"of distribution {DISTRIBUTION} cannot be used" in errors[0] and "scarab_mycode_missing" in errors[0]
    _warned(done.stderr)
    yade = _scarab(installed, "check", case)  # the built-in codes are untouched
    assert yade.returncode == 0 and "Traceback" not in yade.stderr
    alone = _scarab({"PATH": str(SCARAB.parent)}, "run", case, "--code", "mycode", "--out", tmp_path / "alone")
    assert alone.returncode == 2 and "unknown code(s) ['mycode']" in alone.stderr and "warning" not in alone.stderr


def test_the_registry_sets_aside_bad_entry_points_with_their_reason():
    points = [EntryPoint(name, value, GROUP) for name, value in (
        ("yade", "scarab.adapters.registry:YADE"), ("wrongname", "scarab.adapters.registry:YADE"),
        ("Bad-Name", "scarab.adapters.registry:YADE"), ("sweep", "scarab.adapters.registry:YADE"),
        ("nothing", "scarab.adapters.no_such_module:CODE"), ("yade", "scarab.adapters.registry:LIGGGHTS"))]
    registry = Registry(points)
    assert list(registry) == ["yade"] and registry["yade"].executable == "yade"
    problems = registry.problems
    assert len(problems) == 5 and all("of distribution unknown" in line for line in problems)
    for expected, line in zip(("the Code named 'yade'", "'Bad-Name' is not 1-32", "'sweep' is reserved",
                               "cannot be loaded (ModuleNotFoundError", "is ignored: code 'yade' is already"), problems):
        assert expected in line, line
    assert registry.unusable(["yade"]) is None
    assert "entry point 'nothing = scarab.adapters.no_such_module:CODE'" in registry.unusable(["yade", "nothing"])
    unknown = registry.unusable(["scarab", "abaqus"])  # without the native solver: an install to renew
    assert "unknown code(s) ['scarab', 'abaqus']; available: yade" in unknown and "reinstall scarab-dem" in unknown
