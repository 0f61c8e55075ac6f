"""The import contract: Scarab's layers only point down (pyproject.toml's [tool.importlinter],
checked by import-linter). The package is checked as it installs: `adapters/` and
`reports/` are `scarab.adapters` and `scarab.reports` (setuptools' package-dir), which an
editable install does not lay out on disk, so the test lays it out itself."""

import os
import subprocess
import sys
import tomllib
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent


def _installed_layout(folder):
    """The package tree as setuptools installs it, as links to the source files."""
    settings = tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["setuptools"]
    places = settings["package-dir"]
    for package in settings["packages"]:
        parent = package.rsplit(".", 1)[0] if "." in package else None
        source = ROOT / places[package] if package in places else ROOT / places[parent] / package.rsplit(".", 1)[1]
        target = folder.joinpath(*package.split("."))
        target.mkdir(parents=True, exist_ok=True)
        for module in source.glob("*.py"):
            (target / module.name).symlink_to(module)


def test_the_layers_only_point_down(tmp_path):
    _installed_layout(tmp_path)
    lint = Path(sys.executable).with_name("lint-imports")
    done = subprocess.run([str(lint), "--config", str(ROOT / "pyproject.toml"), "--no-cache"],
                          capture_output=True, text=True, cwd=tmp_path, timeout=120,
                          env={**os.environ, "PYTHONPATH": str(tmp_path)})
    assert done.returncode == 0, done.stdout + done.stderr
    assert "Contracts: 1 kept, 0 broken" in done.stdout
