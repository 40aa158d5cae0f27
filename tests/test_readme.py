"""Every result row the README shows is a row of the committed study (renders/study.md), which
`cable-mj study` regenerates: no figure in the README is typed by hand."""

import subprocess
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def versions(relative: str) -> list[list[str]]:
    """The lines of a file under the checkout as it is now and as committed (HEAD): ``make demo``
    rewrites renders/ on the user's machine, whose last bits may differ from the committed run's,
    and a study regenerated but not yet committed is where freshly copied rows come from."""
    committed = subprocess.run(
        ["git", "-C", str(ROOT), "show", f"HEAD:{relative}"], capture_output=True, text=True, check=False
    )
    return [(ROOT / relative).read_text().splitlines(), committed.stdout.splitlines()]


def written_lines(relative: str) -> set[str]:
    """Every line of either version of the file (:func:`versions`)."""
    return set().union(*versions(relative))


def section(title: str) -> str:
    """The README's section under ``## title`` (up to the next ``## ``)."""
    return (ROOT / "README.md").read_text().split(f"## {title}", 1)[1].split("\n## ", 1)[0]


def table_rows(text: str, headers: tuple[str, ...]) -> list[str]:
    """Table rows of ``text``, without the header rows (those starting with one of ``headers``)."""
    return [line for line in text.splitlines() if line.startswith("| ") and not line.startswith(headers)]


def test_readme_result_rows_come_from_the_study():
    study = written_lines("renders/study.md")
    rows = table_rows(section("Results"), ("| method", "| layout"))
    assert len(rows) >= 4
    missing = [row for row in rows if row not in study]
    assert not missing, f"README rows not in renders/study.md (rerun `cable-mj study` and copy): {missing}"


def test_readme_rows_past_the_paper_come_from_their_commands():
    """The tracking, scale and multi-seed tables are copies of the tables their commands wrote."""
    written = set().union(
        *(written_lines(f"renders/{part}") for part in ("track/track.md", "scale/scale.md", "sweep/sweep.md"))
    )
    rows = table_rows(section("Past the paper"), ("| method", "| controller", "| PPO", "| GFS", "| Q-learning"))
    assert len(rows) >= 25
    missing = [row for row in rows if row not in written]
    assert not missing, f"README rows not in renders/*/ (rerun the commands and copy): {missing}"


def test_readme_ppo_budgets_are_the_shipped_files_metadata():
    import json

    past = section("Past the paper")
    for name, label in (("ppo3", "| PPO, N = 3 |"), ("ppo5", "| PPO, N = 5 |"), ("ppo-shared", "| PPO shared")):
        meta = json.loads((ROOT / "controllers" / f"{name}.json").read_text())["metadata"]
        row = next(line for line in past.splitlines() if line.startswith(label))
        assert f"{meta['env_steps'] / 1e6:.2f} M" in row
        assert f"{meta['training_wall_s']:.0f} / {meta['training_cpu_s']:.0f}" in row


def _table_after(lines: list[str], heading: str) -> list[str]:
    start = lines.index(heading) + 2
    end = start
    while end < len(lines) and lines[end].startswith("|"):
        end += 1
    return lines[start:end]


def test_each_ladder_table_of_the_readme_is_the_study_table_of_its_team():
    readme = (ROOT / "README.md").read_text().splitlines()
    studies = versions("renders/study.md")
    for n in (3, 5):
        shown = _table_after(readme, f"N = {n}:")
        assert any(
            f"**N = {n}**: strict successes" in study and shown == _table_after(study, f"**N = {n}**: strict successes")
            for study in studies
        ), f"the README's N = {n} ladder table is not the study's N = {n} success table"
