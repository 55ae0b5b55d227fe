"""Repository hygiene a merge can break silently: no conflict markers left in code or docs."""

from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
MARKERS = ("<<<<<<< ", ">>>>>>> ")


def test_no_merge_conflict_markers():
    files = [*ROOT.glob("*.md"), *ROOT.glob("docs/*.md"), *ROOT.glob("configs/*.json"), ROOT / "Makefile"]
    for folder in ("lerobot_latent", "lerobot_policy_latent_action", "robosuite_tasks", "scripts", "tests"):
        files += (ROOT / folder).rglob("*.py")
    marked = [
        f"{path.relative_to(ROOT)}:{number}"
        for path in files
        for number, line in enumerate(path.read_text(encoding="utf-8").splitlines(), start=1)
        if line.startswith(MARKERS) or line == "======="
    ]
    assert not marked, f"Merge conflict markers left in: {marked}"
