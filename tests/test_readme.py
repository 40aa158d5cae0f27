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
