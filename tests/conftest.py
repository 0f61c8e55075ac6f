"""Shared fixtures: reference cases and runs computed once per test session."""

from pathlib import Path

import pytest

from scarab.case import load_case
from scarab.equilibrium import solve_equilibrium
from scarab.solver import run

CASES = Path(__file__).resolve().parent.parent / "reference_cases"


def case_path(name):
    return CASES / f"{name}.toml"


@pytest.fixture(scope="session")
def paper_case():
    return load_case(case_path("paper_50_balls"))


@pytest.fixture(scope="session")
def paper_run(paper_case):
    return run(paper_case)


@pytest.fixture(scope="session")
def paper_equilibrium(paper_case):
    return solve_equilibrium(paper_case)


def pytest_addoption(parser):
    parser.addoption("--full", action="store_true",
                     help="also run the large hard cases, and the long ones in the peer codes")
