"""What every study part run as a command writes: ``<name>.md`` (the text) and ``<name>.json``
(the rows and the command that made them), atomically, then the text on stdout."""

from __future__ import annotations

import json
import shlex
from pathlib import Path

from cable_mj.io.outputs import OutputFile


def command_line(argv: list[str]) -> str:
    """The command that reproduces this run: ``cable-mj <argv>``."""
    return shlex.join(["cable-mj", *argv])


def publish(out: Path, name: str, command: str, text: str, rows: list[dict]) -> None:
    OutputFile(Path(out) / f"{name}.md", "report").write_text(text)
    OutputFile(Path(out) / f"{name}.json", "report").write_text(
        json.dumps({"command": command, "rows": rows}, indent=1) + "\n"
    )
    print(text)
