"""What every study part run as a command writes: ``<name>.md`` (the text) and ``<name>.json``
(the rows and the command that made them), atomically, then the text on stdout."""

from __future__ import annotations

import json
import sys
from pathlib import Path

from cable_mj.outputs import OutputFile


def command_line(module: str, argv: list[str] | None) -> str:
    """The command that reproduces this run: ``python -m <module> <args>``."""
    return f"python -m {module} " + " ".join(sys.argv[1:] if argv is None else argv)


def publish(out: Path, name: str, command: str, text: str, rows: list[dict]) -> None:
    OutputFile(Path(out) / f"{name}.md", "report").write_text(text)
    OutputFile(Path(out) / f"{name}.json", "report").write_text(json.dumps({"command": command, "rows": rows}, indent=1) + "\n")
    print(text)
