"""Wall and CPU time of `lerobot-latent-study --study=eating`, this code against a reference commit's, in
the same run, and whether both give the same trials.

1. The study is prepared once by this code (`--resume=true` reuses it): the Feed demonstrations, the
   cVAE and the shared-autonomy checkpoints; its recording and training time is printed.
2. Its conditions are then run from copies of that folder (`--resume=true`, without `conditions/`), by
   the reference commit's code (`git archive`, into a scratch folder) and by this code, alternately
   (`--repeats` times each), and timed: wall seconds, and the CPU seconds of the study's process (the
   reference, and this code in one process, `--eating.workers=1`; with `--eating.workers=2` the
   conditions' worker processes, children of a fork server, are not counted, so only its wall time).
3. Every condition's trials (`conditions/<name>.json`) must be byte for byte the same in every run; a
   difference is reported and the script exits with status 1.

The machine's load average is printed before and after every run: on a shared machine compare the two
codes of one run, and prefer the CPU seconds across runs.

    python scripts/bench_studies.py --smoke                     # seconds: a tiny study (CI)

`--smoke` is not a measurement: it prepares a tiny study and runs its conditions once more with this
code's two processes (no reference commit), checking that both give the same trials.
    python scripts/bench_studies.py                             # the --quick study, rational operator
    python scripts/bench_studies.py --operator=expert --size=full --repeats=1
"""

from __future__ import annotations

import argparse
import os
import resource
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

#: The last commit before the eating study's speed-ups (issue 22).
REFERENCE = "403104f"
REPOSITORY = Path(__file__).resolve().parents[1]
#: The study's size flags.
SIZES = {
    "smoke": [
        "--quick=true",
        "--eating.participants=2",
        "--eating.trials=1",
        "--eating.familiarization=1",
        "--eating.demonstrations=4",
        "--eating.train_steps=50",
        "--eating.time_limit_s=2",
    ],
    "quick": ["--quick=true"],
    "full": [],
}
#: The labels of the figures printed (tests/test_bench_smoke.py checks them).
FIGURES = ("this code, the whole study", "this code, 2 processes")
ENV = {"PYNPUT_BACKEND": "dummy", "MUJOCO_GL": "egl", "PYOPENGL_PLATFORM": "egl", "HF_HUB_OFFLINE": "1"}


def load() -> str:
    return "load average " + " ".join(f"{value:.2f}" for value in os.getloadavg())


def study(code: Path, output_dir: Path, flags: list[str]) -> tuple[float, float]:
    """Run the study with the package at `code`; wall seconds and CPU seconds (with the children it waited
    for)."""
    env = os.environ | ENV | {"PYTHONPATH": str(code)}
    command = [sys.executable, "-m", "lerobot_latent.studies.study", f"--output_dir={output_dir}", *flags]
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    start = time.perf_counter()
    done = subprocess.run(command, env=env, cwd=code, capture_output=True, text=True)
    wall = time.perf_counter() - start
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    if done.returncode != 0:
        raise SystemExit(f"{' '.join(command)} failed ({done.returncode}):\n{done.stderr[-3000:]}")
    cpu = (after.ru_utime + after.ru_stime) - (before.ru_utime + before.ru_stime)
    return wall, cpu


def reference_code(commit: str, folder: Path) -> Path:
    """The package at `commit`, extracted into `folder` (the repository itself is not touched)."""
    archive = subprocess.run(
        ["git", "-C", str(REPOSITORY), "archive", commit], capture_output=True, check=True
    )
    folder.mkdir()
    subprocess.run(["tar", "-x", "-C", str(folder)], input=archive.stdout, check=True)
    return folder


def conditions_only(prepared: Path, copy: Path) -> Path:
    """A copy of a prepared study without its conditions and results: what `--resume=true` then runs."""
    shutil.copytree(prepared, copy, ignore=shutil.ignore_patterns("conditions", "results.*", "trials.json"))
    return copy


def trial_files(output_dir: Path) -> dict[str, bytes]:
    return {path.name: path.read_bytes() for path in sorted((output_dir / "conditions").glob("*.json"))}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--size", choices=list(SIZES), default="quick")
    parser.add_argument("--smoke", action="store_true", help="the tiny size, one repeat (seconds)")
    parser.add_argument("--operator", default="rational", help="--operator.type of the study")
    parser.add_argument("--reference", default=REFERENCE, help="the commit to compare against")
    parser.add_argument("--repeats", type=int, default=1, help="runs of each code, alternating")
    parser.add_argument("--keep", type=Path, default=None, help="prepare the study here and keep it")
    args = parser.parse_args()
    size = "smoke" if args.smoke else args.size
    flags = ["--study=eating", f"--operator.type={args.operator}", *SIZES[size]]
    with tempfile.TemporaryDirectory(prefix="bench_studies_") as tmp:
        scratch = Path(tmp)
        prepared = args.keep or scratch / "prepared"
        print(f"eating study, size {size}, operator {args.operator}; {load()}")
        wall, cpu = study(REPOSITORY, prepared, [*flags, "--resume=true"])
        reference = trial_files(prepared)
        print(f"this code, the whole study (prepared in {prepared}): {wall:.0f} s wall, {cpu:.0f} s CPU")
        codes = {"this code, 2 processes": (REPOSITORY, ["--eating.workers=2"])}
        if not args.smoke:
            codes = {
                f"reference {args.reference}": (reference_code(args.reference, scratch / "reference"), []),
                "this code, 1 process": (REPOSITORY, ["--eating.workers=1"]),
                **codes,
            }
        times: dict[str, list[tuple[float, float]]] = {name: [] for name in codes}
        same = True
        for repeat in range(args.repeats):
            for run, (name, (code, extra)) in enumerate(codes.items()):
                output_dir = conditions_only(prepared, scratch / f"run_{repeat}_{run}")
                print(f"  {name}: conditions ... ({load()})", flush=True)
                times[name].append(study(code, output_dir, [*flags, *extra, "--resume=true"]))
                if trial_files(output_dir) != reference:
                    same = False
                    print(f"  {name}: the trials differ from the prepared study's")
                shutil.rmtree(output_dir)
        print(f"\nthe eating study's conditions ({size}, {args.operator}), best of {args.repeats}; {load()}")
        print("| code | wall s | CPU s |\n|---|---|---|")
        for name, runs in times.items():
            walls, cpus = zip(*runs, strict=True)
            cpu = f"{min(cpus):.0f}" if name != "this code, 2 processes" else "(workers not counted)"
            print(f"| {name} | {min(walls):.0f} | {cpu} |")
        print(f"same trials in every run: {same}")
    if not same:
        raise SystemExit(1)


if __name__ == "__main__":
    main()
