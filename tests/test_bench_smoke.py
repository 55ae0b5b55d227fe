"""Every `scripts/bench_*.py` runs at its `--smoke` size and prints its figures, so that an API change
breaks the build rather than the next measurement (a new benchmark is picked up by the glob).

Each script names the labels of the figures it prints (ours and the baselines measured in the same run)
in a module-level `FIGURES` tuple; every label must appear on a printed line with a finite number. The
scripts run as subprocesses, as many at a time as the machine has cores (they are mostly start-up).
"""

import ast
import os
import re
import subprocess
import sys
from concurrent.futures import Future, ThreadPoolExecutor
from pathlib import Path

import pytest

BENCHES = sorted((Path(__file__).parents[1] / "scripts").glob("bench_*.py"))


def figures(script: Path) -> tuple[str, ...]:
    """The script's `FIGURES`, read without importing it."""
    for node in ast.parse(script.read_text()).body:
        if isinstance(node, ast.Assign) and any(getattr(t, "id", None) == "FIGURES" for t in node.targets):
            return tuple(ast.literal_eval(node.value))
    pytest.fail(f"{script.name} declares no FIGURES: add a tuple of the labels of the figures it prints.")


def smoke(script: Path, cwd: Path) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, str(script), "--smoke"],
        cwd=cwd,
        capture_output=True,
        text=True,
        timeout=600,
    )


@pytest.fixture(scope="module")
def smokes(request, tmp_path_factory) -> dict[str, Future]:
    """The `--smoke` runs of the selected scripts, started together at the first test that needs one."""
    selected = [
        item.callspec.params["script"]
        for item in request.session.items
        if getattr(item, "module", None) is request.module and hasattr(item, "callspec")
    ]
    cwd = tmp_path_factory.mktemp("bench_smoke")
    with ThreadPoolExecutor(max_workers=os.cpu_count() or 1) as pool:
        yield {script.name: pool.submit(smoke, script, cwd) for script in selected}


@pytest.mark.parametrize("script", BENCHES, ids=[path.stem for path in BENCHES])
def test_bench_smoke_prints_its_figures(script: Path, smokes: dict[str, Future]):
    labels = figures(script)
    assert labels, f"{script.name}: FIGURES is empty"
    run = smokes[script.name].result()
    assert run.returncode == 0, f"{script.name} --smoke exited {run.returncode}:\n{run.stderr[-3000:]}"
    lines = run.stdout.splitlines()
    for label in labels:
        printed = [line for line in lines if label in line]
        assert printed, f"{script.name} printed no {label!r} figure:\n{run.stdout}"
        for line in printed:
            assert re.search(r"\d", line), f"{script.name}: no figure on {line!r}"
            assert not re.search(r"\b(nan|inf)\b", line, re.IGNORECASE), f"{script.name}: {line!r}"
