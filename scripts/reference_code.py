"""The benchmarks' reference: the previous code timed beside the current code, in the same run.

`Versions` starts one child Python per source tree (the current checkout and the package sources of a
reference commit, exported with `git archive` into a scratch folder), each importing the same benchmark
script with its own tree first on its path. They never share an interpreter (two versions' LeRobot
registrations would clash), and the parent asks them for one measurement at a time, alternating which
goes first, so the machine's drift falls on both alike. Not a benchmark itself (no `bench_` prefix).
"""

from __future__ import annotations

import importlib
import os
import pickle
import subprocess
import sys
import tempfile
import traceback
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parent.parent
#: The packages a source tree holds (what a reference commit's export contains).
PACKAGES = ("lerobot_latent", "lerobot_policy_latent_action", "robosuite_tasks")
#: The code before the control-path speed-up (issue 22): the default reference of the benchmarks.
REFERENCE_COMMIT = "403104f"


class CodeProcess:
    """A child Python that imports `module` (a script in scripts/) with `tree`'s packages first on its
    path and runs the module's functions on request: `call(name, *args)` returns the result."""

    def __init__(self, tree: Path, module: str):
        env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(tree), str(ROOT / "scripts")])}
        self.process = subprocess.Popen(
            [sys.executable, __file__, module, str(tree)],
            stdin=subprocess.PIPE,
            stdout=subprocess.PIPE,
            env=env,
        )

    def call(self, name: str, *args: Any) -> Any:
        pickle.dump((name, args), self.process.stdin)
        self.process.stdin.flush()
        ok, value = pickle.load(self.process.stdout)
        if not ok:
            raise RuntimeError(f"{name} failed in the child process:\n{value}")
        return value

    def close(self) -> None:
        self.process.stdin.close()
        self.process.wait()


class Versions:
    """`previous` (the code of `commit`) and `current` (this checkout) as `CodeProcess`es of `module`;
    `commit=None` starts only `current`. Use as a context manager (removes the exported tree)."""

    def __init__(self, module: str, commit: str | None):
        self.commit = commit
        self.scratch = tempfile.TemporaryDirectory(prefix="reference_code_")
        self.processes: dict[str, CodeProcess] = {}
        if commit is not None:
            tree = Path(self.scratch.name)
            archive = subprocess.run(
                ["git", "-C", str(ROOT), "archive", commit, *PACKAGES], capture_output=True, check=False
            )
            if archive.returncode:
                error = archive.stderr.decode().strip()
                raise SystemExit(f"--reference={commit}: git archive failed: {error}")
            subprocess.run(["tar", "-x", "-C", str(tree)], input=archive.stdout, check=True)
            self.processes["previous"] = CodeProcess(tree, module)
        self.processes["current"] = CodeProcess(ROOT, module)

    def __enter__(self) -> Versions:
        return self

    def __exit__(self, *exc: object) -> None:
        for process in self.processes.values():
            process.close()
        self.scratch.cleanup()

    def call_all(self, name: str, *args: Any) -> dict[str, Any]:
        """`name(*args)` in every version, one after the other."""
        return {label: process.call(name, *args) for label, process in self.processes.items()}

    def interleaved(self, name: str, *args: Any, rounds: int) -> dict[str, list[Any]]:
        """`rounds` calls of `name(*args)` per version, alternating versions and which goes first."""
        results: dict[str, list[Any]] = {label: [] for label in self.processes}
        labels = list(self.processes)
        for i in range(rounds):
            for label in labels if i % 2 == 0 else labels[::-1]:
                results[label].append(self.processes[label].call(name, *args))
        return results


def serve(module_name: str, tree: str) -> None:
    """The child's loop: answer `(name, args)` requests on stdin with `(ok, value)` on stdout."""
    requests, replies = sys.stdin.buffer, os.fdopen(os.dup(1), "wb")
    os.dup2(2, 1)  # prints go to stderr, the pipe carries only replies
    module = importlib.import_module(module_name)
    package = importlib.import_module("lerobot_latent")
    if not Path(package.__file__).resolve().is_relative_to(Path(tree).resolve()):
        raise SystemExit(f"the child imported lerobot_latent from {package.__file__}, not from {tree}")
    while True:
        try:
            name, args = pickle.load(requests)
        except EOFError:
            return
        try:
            reply = (True, getattr(module, name)(*args))
        except Exception:  # reported to the parent, which raises
            reply = (False, traceback.format_exc())
        pickle.dump(reply, replies)
        replies.flush()


if __name__ == "__main__":
    serve(sys.argv[1], sys.argv[2])
