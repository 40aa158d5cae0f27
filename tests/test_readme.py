"""Every result row the README shows is a row of the committed study (renders/study.md), which
`cable-mj study` regenerates: no figure in the README is typed by hand."""

from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def test_readme_result_rows_come_from_the_study():
    study = (ROOT / "renders" / "study.md").read_text().splitlines()
    readme = (ROOT / "README.md").read_text()
    section = readme.split("## Results", 1)[1].split("\n## ", 1)[0]
    rows = [line for line in section.splitlines() if line.startswith("| ") and not line.startswith("| method")
            and not line.startswith("| layout")]
    assert len(rows) >= 4
    missing = [row for row in rows if row not in study]
    assert not missing, f"README rows not in renders/study.md (rerun `cable-mj study` and copy): {missing}"


def test_readme_rows_past_the_paper_come_from_their_commands():
    """The tracking, scale and multi-seed tables are copies of the tables their commands wrote."""
    readme = (ROOT / "README.md").read_text()
    section = readme.split("## Past the paper", 1)[1].split("\n## ", 1)[0]
    written = set()
    for part in ("track/track.md", "scale/scale.md", "sweep/sweep.md"):
        written |= set((ROOT / "renders" / part).read_text().splitlines())
    rows = [line for line in section.splitlines() if line.startswith("| ") and not line.startswith("| method")
            and not line.startswith("| controller") and not line.startswith("| PPO") and not line.startswith("| GFS")
            and not line.startswith("| Q-learning")]
    assert len(rows) >= 25
    missing = [row for row in rows if row not in written]
    assert not missing, f"README rows not in renders/*/ (rerun the commands and copy): {missing}"


def test_readme_ppo_budgets_are_the_shipped_files_metadata():
    import json

    readme = (ROOT / "README.md").read_text()
    section = readme.split("## Past the paper", 1)[1].split("\n## ", 1)[0]
    for name, label in (("ppo3", "| PPO, N = 3 |"), ("ppo5", "| PPO, N = 5 |"), ("ppo-shared", "| PPO shared")):
        meta = json.loads((ROOT / "controllers" / f"{name}.json").read_text())["metadata"]
        row = next(line for line in section.splitlines() if line.startswith(label))
        assert f"{meta['env_steps'] / 1e6:.2f} M" in row
        assert f"{meta['training_wall_s']:.0f} / {meta['training_cpu_s']:.0f}" in row
