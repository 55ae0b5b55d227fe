"""End to end: `lerobot-latent-reproduce` at smaller-than-`--quick` settings writes the promised outputs."""

import json
import subprocess
import sys

import pytest

from lerobot_latent.evaluation.reproduce import REACH_STYLE, ReproduceConfig

TASKS = ["planar_sine", "planar_rotate", "planar_circle", "planar_reach"]
MODELS = ["pca", "ae", "vae", "cae", "cvae"]
JOYSTICK = {
    "zero_input_ratio",
    "zero_input_moving_ratio",
    "moving_fraction",
    "zero_joint_speed",
    "zero_tool_speed",
    "moving_joint_speed",
    "moving_tool_speed",
    "zero_tool_speed_ratio",
    "reachable_fraction",
}
PROPORTIONAL = {"monotone_fraction", "max_step_ratio", "zero_slope_ratio"}
EXPECTED = {
    "planar_sine": {"recon_rel_pca", "control_rel_pca", "r2", *JOYSTICK, *PROPORTIONAL},
    "planar_rotate": {"recon_rel_pca", "control_rel_pca", "r2", *JOYSTICK, *PROPORTIONAL},
    "planar_circle": {"recon_rel_pca", "control_rel_pca", "latent_angle_deg", *JOYSTICK},
    "planar_reach": {
        "recon_rel_pca",
        "control_rel_pca",
        "reach_final_dist",
        "reach_path_length",
        "reach_full_final_dist",
        "reach_full_path_length",
        *JOYSTICK,
    },
}


def test_reproduce_quick_writes_results_schema_and_figures(tmp_path):
    output_dir = tmp_path / "reproduce"
    command = [
        sys.executable,
        "-m",
        "lerobot_latent.evaluation.reproduce",
        f"--output_dir={output_dir}",
        "--quick=true",
        "--seeds=2",
        "--num_pairs=300",
        "--steps=50",
        "--control_pairs=20",
        "--control_iterations=5",
        "--seeds_per_job=1",
    ]
    subprocess.run(command, check=True, capture_output=True, timeout=300)
    results = json.loads((output_dir / "results.json").read_text())
    assert list(results) == [*TASKS, REACH_STYLE]
    assert list(results[REACH_STYLE]) == MODELS
    assert set(results[REACH_STYLE]["cvae"]) == EXPECTED["planar_reach"]
    for task in TASKS:
        assert list(results[task]) == MODELS
        for model in MODELS:
            assert set(results[task][model]) == EXPECTED[task]
            for value in results[task][model].values():
                assert set(value) == {"mean", "std", "n"} and value["n"] == 2
                assert isinstance(value["mean"], float) and value["std"] >= 0
        assert results[task]["pca"]["recon_rel_pca"]["mean"] == pytest.approx(1.0)
        assert (output_dir / f"figure_{task}.png").stat().st_size > 10_000
    table = (output_dir / "results.md").read_text()
    assert "(0.0374 ± 0.004)" in table  # the paper's Sine cVAE accuracy, next to ours
    run = json.loads((output_dir / "run.json").read_text())
    assert run["config"]["seeds"] == 2 and run["timings_s"]["total_s"] > 0 and run["timings_s"]["cpu_s"] > 0
    lines = [json.loads(line) for line in (output_dir / "measured.jsonl").read_text().splitlines()]
    assert sorted((r["task"], r["model"], r["seed"]) for r in lines) == sorted(
        (t, m, s) for t in TASKS for m in MODELS for s in range(2)
    )
    for task in TASKS:
        reach = results[task]["pca"].get("reach_full_final_dist")
        if reach is not None:  # ±1 is in the paper's grid: the variant is never closer
            assert reach["mean"] >= results[task]["pca"]["reach_final_dist"]["mean"] - 1e-12


def test_jobs_group_seeds_and_put_every_model_of_the_first_group_first_pca_leading(tmp_path):
    from lerobot_latent.evaluation.reproduce import make_jobs

    jobs = make_jobs(ReproduceConfig(seeds=7, seeds_per_job=5), tmp_path)
    assert len(jobs) == 2 * len(TASKS) * len(MODELS)
    assert [job.seeds for job in jobs[:20]] == [(0, 1, 2, 3, 4)] * 20
    assert all(job.seeds == (5, 6) for job in jobs[20:])
    assert [job.model == "pca" for job in jobs[:20]] == [True] * 4 + [False] * 16
    assert sum(job.save_dir is not None for job in jobs) == len(TASKS) * len(MODELS)


def test_quick_preset_and_bad_input():
    quick = ReproduceConfig(quick=True)
    assert (quick.seeds, quick.num_pairs) == (3, 3000)
    assert ReproduceConfig(quick=True, seeds=5).seeds == 5
    with pytest.raises(ValueError, match="include 'pca'"):
        ReproduceConfig(models=["cvae"])
    with pytest.raises(ValueError, match="unknown task"):
        ReproduceConfig(tasks=["planar_square"])
    with pytest.raises(ValueError, match="--seeds_per_job"):
        ReproduceConfig(seeds_per_job=0)


def test_refuses_a_non_empty_output_dir(tmp_path):
    (tmp_path / "keep.txt").write_text("x")
    from lerobot_latent.evaluation.reproduce import prepare_output_dir

    with pytest.raises(FileExistsError, match="--overwrite=true"):
        prepare_output_dir(ReproduceConfig(output_dir=str(tmp_path)))


def test_resume_runs_only_the_missing_jobs_and_gives_the_same_results(tmp_path):
    from lerobot_latent.evaluation.reproduce import reproduce

    settings = dict(
        output_dir=str(tmp_path / "run"),
        tasks=["planar_sine"],
        models=["pca", "cae"],
        seeds=2,
        seeds_per_job=1,
        num_pairs=600,
        steps=50,
        control_pairs=10,
        control_iterations=3,
        workers=1,
    )
    first = reproduce(ReproduceConfig(**settings))
    log = tmp_path / "run" / "measured.jsonl"
    lines = log.read_text().splitlines()
    kept = [line for line in lines if json.loads(line)["model"] == "pca" or json.loads(line)["seed"] == 0]
    log.write_text("\n".join(kept) + "\n")  # as if interrupted before the cAE of seed 1
    with pytest.raises(ValueError, match="--steps=50 \\(now 60\\)"):
        reproduce(ReproduceConfig(**{**settings, "steps": 60, "resume": True}))
    resumed = reproduce(ReproduceConfig(**{**settings, "workers": 2, "resume": True}))
    assert resumed == first
    run = json.loads((tmp_path / "run" / "run.json").read_text())
    assert run["resumed_models"] == len(kept) == 3
    assert len(log.read_text().splitlines()) == 4


def test_reach_is_reported_with_the_style_latent_beside_todays(tmp_path):
    """`--reach_style` (on by default) trains Reach's models again with the paper's decoder and loss on the
    same dataset, and `results.md` shows both; off, or with the style settings already, it is not run."""
    from lerobot_latent.evaluation.reproduce import make_jobs, reach_style, reproduce

    settings = dict(
        output_dir=str(tmp_path / "run"),
        tasks=["planar_reach"],
        models=["pca", "cvae"],
        seeds=1,
        num_pairs=400,
        steps=60,
        control_pairs=5,
        control_iterations=2,
        workers=1,
    )
    results = reproduce(ReproduceConfig(**settings))
    assert list(results) == ["planar_reach", REACH_STYLE]
    style = results[REACH_STYLE]
    assert style["pca"]["recon_rel_pca"]["mean"] == pytest.approx(1.0)
    assert (
        style["cvae"]["reach_final_dist"]["mean"]
        != results["planar_reach"]["cvae"]["reach_final_dist"]["mean"]
    )
    table = (tmp_path / "run" / "results.md").read_text()
    today, paper = results["planar_reach"]["cvae"]["reach_final_dist"]["mean"], "(0.48)"
    row = next(line for line in table.splitlines() if line.startswith("| cvae |") and "→" in line)
    assert f"{today:.3g} → {style['cvae']['reach_final_dist']['mean']:.3g} {paper}" in row
    assert f"## {REACH_STYLE}" in table
    saved = json.loads(
        (tmp_path / "run" / "models" / "planar_reach_style_latent" / "cvae" / "config.json").read_text()
    )
    assert (saved["exact_zero_input"], saved["proportional_weight"]) == (False, 0.0)
    assert len((tmp_path / "run" / "measured_reach_style.jsonl").read_text().splitlines()) == 2
    jobs = make_jobs(ReproduceConfig(**settings), tmp_path, style=True)
    assert {(job.task, job.train.exact_zero_input, job.train.proportional_weight) for job in jobs} == {
        ("planar_reach", False, 0.0)
    }
    assert not reach_style(ReproduceConfig(**settings, reach_style=False))
    assert not reach_style(ReproduceConfig(**settings, exact_zero_input=False, proportional_weight=0.0))
    assert not reach_style(ReproduceConfig(**{**settings, "tasks": ["planar_sine"]}))
