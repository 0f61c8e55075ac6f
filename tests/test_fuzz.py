"""Fuzzed case files (issue 14): every mutation of a reference case ends `scarab check` and
`scarab run` in exit 0, 1 or 2 with a message: never a traceback, a hang or memory without
bound.

An example takes a reference case (reference_cases/*.toml, reference_cases/hard/*.toml)
and mutates one or two spots of it: a value replaced by an extreme or by the wrong type, a
table or a list where a scalar belongs or the other way round, a key deleted, added or
duplicated, a number scaled, a list cut or grown, a value nested 2000 deep. It writes the
file and runs `scarab check`; where the check finds it valid, `scarab run` too, on a copy
cut to RUN_STEPS steps where its step allows. The commands run in a worker process under
an address-space limit (MEMORY_CAP) that calls scarab.cli.main as the `scarab` script
does, one example after another (a new interpreter costs 0.5 s an example); an example
that outlives its time limit kills the worker and fails, and the worker's resident memory
must stay below MEMORY_BOUND. `test_the_script_under_caps` runs the installed `scarab`
script itself, one capped process each, on the issue's own extreme files.
SCARAB_FUZZ_EXAMPLES sets the number of examples (default 500, derandomized: the same
examples in every run; about 10 s here).
"""

import copy
import itertools
import json
import math
import os
import resource
import select
import shutil
import subprocess
import sys
import time
import tomllib
from collections import Counter
from fractions import Fraction
from pathlib import Path

import pytest
import tomli_w
from conftest import CASES
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from scarab.case.files import merged

CASE_FILES = sorted(CASES.glob("*.toml")) + sorted((CASES / "hard").glob("*.toml"))
EXAMPLES = int(os.environ.get("SCARAB_FUZZ_EXAMPLES", "500"))
MEMORY_CAP = 3 * 2**30    # bytes of address space a worker (or the script) may have
MEMORY_BOUND = 2**30      # bytes of resident memory the worker may reach over all examples
CHECK_SECONDS = 20.0      # time limit of one `scarab check`
RUN_SECONDS = 40.0        # of one cut `scarab run`
RUN_STEPS = 200           # steps of a cut run
MARK = "@@scarab-fuzz@@"

EXTREMES = [
    0, -1, 1, 0.0, -0.0, 1e308, -1e308, 1e-300, 5e-324, 10**20, -(10**20), 2**63, 10**400,
    math.nan, math.inf, -math.inf, "nan", "inf", "1e308", "", "x\n", "a\u0000b", "../../etc/passwd", True,
    [], [1, [2]], {"a": 1}, [{"a": 1}], [1e308, 1e308, 1e308], [0.0, 0.0], [-1e308, 0.0, 1e308],
]
NUMBERS = [0, -1, 2**53 + 1, 10**20, 10**400, 0.0, -1.0, 1e308, 1e-300, 5e-324, math.nan, math.inf]
FACTORS = [0.0, -1.0, 1e-300, 1e-10, 1e-3, 0.5, 2.0, 1e3, 1e10, 1e300]
KINDS = ["extreme", "number", "scale", "scale", "scale", "delete", "add", "wrap", "table", "resize",
         "duplicate", "nest"]

# The worker: reads argv lists (JSON lines), runs scarab.cli.main on each with its output
# captured, answers with MARK and JSON: exit code, output, seconds, peak memory.
WORKER = f"""
import contextlib, io, json, resource, sys, time, traceback
from scarab.cli import main
for line in sys.stdin:
    argv = json.loads(line)
    out, err = io.StringIO(), io.StringIO()
    started = time.perf_counter()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        try:
            code = main(argv)
        except SystemExit as exc:
            code = exc.code
        except BaseException:
            traceback.print_exc(file=err)
            code = "raised"
    answer = dict(code=code, output=out.getvalue() + err.getvalue(), seconds=time.perf_counter() - started,
                  peak=resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024)
    print({MARK!r} + json.dumps(answer), flush=True)
"""


def _cap_memory():
    resource.setrlimit(resource.RLIMIT_AS, (MEMORY_CAP, MEMORY_CAP))


def _capped_environment():
    """One BLAS and OpenMP thread: their per-thread buffers would crowd the address space."""
    return {**os.environ, "OPENBLAS_NUM_THREADS": "1", "OMP_NUM_THREADS": "1"}


class Worker:
    """A capped process that runs scarab commands in turn; restarted after a failure."""

    def __init__(self):
        self.process = None

    def _start(self):
        self.process = subprocess.Popen(
            [sys.executable, "-c", WORKER], stdin=subprocess.PIPE, stdout=subprocess.PIPE,
            stderr=subprocess.STDOUT, preexec_fn=_cap_memory, env=_capped_environment(),
        )
        self.pending, self.noise = b"", []

    def stop(self):
        if self.process is not None:
            self.process.kill()
            self.process.wait()
            self.process = None

    def ask(self, argv, seconds):
        """The worker's answer to `argv` (a dict), or a dict with code "timeout" or "died"."""
        if self.process is None:
            self._start()
        self.process.stdin.write((json.dumps(argv) + "\n").encode())
        self.process.stdin.flush()
        deadline = time.monotonic() + seconds
        while True:
            line = self._line(deadline)
            if isinstance(line, dict):
                self.stop()
                return line
            if line.startswith(MARK):
                return json.loads(line[len(MARK):])
            self.noise.append(line)

    def _line(self, deadline):
        """The worker's next output line, or a dict saying why there is none."""
        descriptor = self.process.stdout.fileno()
        while b"\n" not in self.pending:
            left = deadline - time.monotonic()
            if left <= 0 or not select.select([descriptor], [], [], left)[0]:
                return {"code": "timeout", "output": "\n".join(self.noise)}
            chunk = os.read(descriptor, 1 << 16)
            if not chunk:
                return {"code": "died", "output": "\n".join(self.noise + [self.pending.decode(errors="replace")])}
            self.pending += chunk
        line, self.pending = self.pending.split(b"\n", 1)
        return line.decode(errors="replace")


@pytest.fixture(scope="module")
def worker():
    capped = Worker()
    yield capped
    capped.stop()


def _spots(value, path=()):
    """(container, key or index, path) of every value inside a TOML document."""
    items = value.items() if isinstance(value, dict) else enumerate(value) if isinstance(value, list) else ()
    for key, inner in items:
        yield value, key, path + (key,)
        yield from _spots(inner, path + (key,))


def _extreme(draw, pool):
    """A copy of a value of `pool` (a copy: a later mutation must not change the pool)."""
    return copy.deepcopy(draw(st.sampled_from(pool)))


def _mutate(draw, doc, kind):
    """Change one spot of `doc` in place as `kind` says; return what was done, as text."""
    container, key, path = draw(st.sampled_from(list(_spots(doc))))
    value = container[key]
    where = ".".join(map(str, path))
    if kind == "scale" and isinstance(value, (int, float)) and not isinstance(value, bool):
        factor = draw(st.sampled_from(FACTORS))
        container[key] = value * factor if isinstance(value, float) else int(value * Fraction(factor))
        return f"{where} scaled by {factor}"
    if kind == "delete" and isinstance(container, dict):
        del container[key]
        return f"delete {where}"
    if kind == "add" and isinstance(value, dict):
        value[draw(st.sampled_from(["extra", "x", "name", "id", "dt"]))] = _extreme(draw, EXTREMES)
        return f"add a key to {where}"
    if kind == "wrap":
        container[key] = [value] if not isinstance(value, list) or not value else value[0]
        return f"wrap or unwrap {where}"
    if kind == "table":
        container[key] = {"value": value} if not isinstance(value, dict) else _extreme(draw, EXTREMES)
        return f"a table for a value (or back) at {where}"
    if kind == "resize" and isinstance(value, list) and value:
        container[key] = value[1:] if draw(st.booleans()) else value + value[:1]
        return f"resize {where}"
    container[key] = _extreme(draw, NUMBERS if kind == "number" else EXTREMES)
    return f"{where} = {container[key]!r}"


def _keyed_line(draw, lines):
    """The index of a top-level `key = value` line of `lines`, or None."""
    keyed = [k for k, line in enumerate(lines) if " = " in line and not line.startswith(" ")]
    return draw(st.sampled_from(keyed)) if keyed else None


def _duplicate_a_line(draw, text):
    """The text with one `key = value` line given twice: TOML forbids duplicate keys."""
    lines = text.splitlines()
    k = _keyed_line(draw, lines)
    return text if k is None else "\n".join(lines[: k + 1] + lines[k:]) + "\n"


def _nest_a_value(draw, text):
    """The text with one value replaced by arrays or inline tables nested 2000 deep."""
    lines = text.splitlines()
    k = _keyed_line(draw, lines)
    if k is None:
        return text
    opening, closing = draw(st.sampled_from([("[", "]"), ("{a = ", "}")]))
    lines[k] = lines[k].split(" = ")[0] + " = " + opening * 2000 + "1" + closing * 2000
    return "\n".join(lines) + "\n"


TEXT_MUTATIONS = {"duplicate": _duplicate_a_line, "nest": _nest_a_value}


def _flattened(doc, path):
    """`doc` (read from `path`) with the bases it extends merged in, as the loader merges
    them; None if its `extends` does not name a readable case file."""
    base = doc.get("case", {}).get("extends") if isinstance(doc.get("case"), dict) else None
    if base is None:
        return doc
    try:
        base_path = path.parent / base
        base_doc = _flattened(tomllib.loads(base_path.read_text()), base_path)
    except (OSError, ValueError, TypeError):  # a mutated extends
        return None
    if base_doc is None:
        return None
    flat = merged(base_doc, doc)
    del flat["case"]["extends"]
    return flat


def _cut_for_a_run(doc):
    """The case as a short run: end_time = RUN_STEPS dt where dt and end_time are positive
    finite numbers, and no relaxation resets (they would fall after the new end time)."""
    control = doc.get("control")
    dt, end = (control.get("dt"), control.get("end_time")) if isinstance(control, dict) else (None, None)
    if all(isinstance(v, float) and 0.0 < v < math.inf for v in (dt, end)):
        control["end_time"] = min(end, RUN_STEPS * dt)
        doc.pop("relaxation", None)
    return doc


@st.composite
def examples(draw):
    """(what was done, the mutated case's text, the same cut to a short run or None)."""
    path = draw(st.sampled_from(CASE_FILES))
    doc = tomllib.loads(path.read_text())
    meta = doc.get("case", {})
    if "extends" in meta:  # the mutated file lives elsewhere: its base by absolute path
        meta["extends"] = str((path.parent / meta["extends"]).resolve())
    kinds = [draw(st.sampled_from(KINDS)) for _ in range(draw(st.sampled_from([1, 1, 1, 2])))]
    done = "; ".join(_mutate(draw, doc, kind) for kind in kinds if kind not in TEXT_MUTATIONS)
    text = tomli_w.dumps(doc)
    on_text = [kind for kind in kinds if kind in TEXT_MUTATIONS]
    if on_text:
        return f"{path.name}: {done}; {on_text[0]} a value", TEXT_MUTATIONS[on_text[0]](draw, text), None
    flat = _flattened(doc, path)
    return f"{path.name}: {done}", text, None if flat is None else tomli_w.dumps(_cut_for_a_run(flat))


def _assert_clean(answer, argv, what, seconds):
    """Exit 0, 1 or 2 within `seconds` and MEMORY_BOUND; a failure is one line,
    `scarab: error: ...`."""
    output = answer["output"]
    assert answer["code"] in (0, 1, 2), f"{what}: {argv[0]} ended with {answer['code']}:\n{output}"
    assert "Traceback" not in output, f"{what}:\n{output}"
    assert answer["seconds"] < seconds, f"{what}: {argv[0]} took {answer['seconds']:.1f} s"
    assert answer["peak"] < MEMORY_BOUND, f"{what}: the worker reached {answer['peak'] / 2**20:.0f} MiB"
    if answer["code"] != 0:
        assert output.startswith("scarab: error: ") and output.count("\n") == 1, f"{what}: one line expected:\n{output}"


def test_mutated_cases(worker, tmp_path):
    """Every mutation ends in exit 0, 1 or 2 within its time and memory; and the examples
    reach valid checks, refused ones and runs (a harness whose mutations all failed to
    parse would not)."""
    outcomes = Counter()
    counter = itertools.count()

    @settings(max_examples=EXAMPLES, derandomize=True, deadline=None, database=None,
              suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])
    @given(examples())
    def examine(example):
        what, text, cut = example
        folder = tmp_path / str(next(counter))
        folder.mkdir()
        path = folder / "case.toml"
        path.write_text(text)
        argv = ["check", str(path)]
        answer = worker.ask(argv, CHECK_SECONDS)
        _assert_clean(answer, argv, what, CHECK_SECONDS)
        outcomes["check", answer["code"]] += 1
        if cut is not None and answer["code"] == 0:
            path.write_text(cut)
            argv = ["run", str(path), "--out", str(folder / "out")]
            answer = worker.ask(argv, RUN_SECONDS)
            _assert_clean(answer, argv, what, RUN_SECONDS)
            outcomes["run", answer["code"]] += 1
        shutil.rmtree(folder)

    examine()
    for outcome in (("check", 0), ("check", 2), ("run", 0)):
        assert outcomes[outcome] > 0, (outcome, outcomes)


ISSUE_FILES = {  # what the issue found, as edits of paper_50_balls.toml
    "a grid of 1e8 balls": ("[balls]\n", "[balls]\n[[balls.grid]]\nx = [{lattice}]\ny = [{lattice}]\nz = [{lattice}]\n"
                            "radius = 0.001\nmass = 0.02\n"),
    "a random cloud of 1e7": ("[balls]\n", "[balls]\n[[balls.random]]\ncount = 10000000\n"
                              "box = [[10.0, 10.0, 10.0], [1000.0, 1000.0, 1000.0]]\nradius = 0.01\n"
                              "density = 1000.0\nseed = 1\n"),
    "extends /dev/zero": ("[case]", '[case]\nextends = "/dev/zero"'),
    "a ledger of 1e10 rows": ("dt = 1.75e-6\nend_time = 0.016", "dt = 1e-9\nend_time = 100.0"),
    "end_time 1e308": ("end_time = 0.016", "end_time = 1e308"),
    "dt 1e-300": ("dt = 1.75e-6", "dt = 1e-300"),
    "velocity 1e308": ("mass = 0.02", "mass = 0.02\nvelocity = [1e308, 0.0, 0.0]"),
    "stiffness 1e308": ("normal_stiffness = 2.3e8", "normal_stiffness = 1e308"),
}


@pytest.mark.parametrize("name", list(ISSUE_FILES))
def test_the_script_under_caps(name, tmp_path):
    """The installed `scarab` script, one process, capped: `run` on each of the issue's
    files is refused at once, in one line (exit 2)."""
    old, new = ISSUE_FILES[name]
    text = (CASES / "paper_50_balls.toml").read_text()
    assert old in text
    lattice = ", ".join(repr(0.002 * k) for k in range(465))
    path = tmp_path / "case.toml"
    path.write_text(text.replace(old, new.format(lattice=lattice), 1))
    script = Path(sys.executable).parent / "scarab"
    started = time.perf_counter()
    done = subprocess.run([str(script), "run", str(path), "--out", str(tmp_path / "out")], capture_output=True,
                          text=True, timeout=60, preexec_fn=_cap_memory, env=_capped_environment())
    assert time.perf_counter() - started < 30
    assert done.returncode == 2, done.stderr
    assert done.stdout == "" and done.stderr.count("\n") == 1 and done.stderr.startswith(f"scarab: error: {path}")
