"""The output layer: checked before compute, atomic for files, written through for devices and
pipes, symlinks kept, one writer per output, stale temp files cleaned, directories swapped whole."""

from __future__ import annotations

import os
import stat
import threading
import time

import pytest

from cable_mj import cli
from cable_mj.errors import CableMJError
from cable_mj.io.outputs import TEMP_INFIX, OutputDir, OutputFile, claim


def leftovers(directory) -> list[str]:
    """Temp siblings and lock files the output layer must not leave behind."""
    return sorted(n for n in os.listdir(directory) if TEMP_INFIX in n or n.endswith(".lock"))


def test_regular_file_is_replaced_atomically_and_keeps_its_mode(tmp_path):
    path = tmp_path / "a.json"
    path.write_text("old")
    path.chmod(0o640)
    out = OutputFile(path)
    with claim(out):
        out.write_text("new")
    assert path.read_text() == "new" and stat.S_IMODE(path.stat().st_mode) == 0o640
    assert leftovers(tmp_path) == []


def test_missing_parents_are_created_at_claim_and_removed_if_nothing_was_written(tmp_path):
    out = OutputFile(tmp_path / "x" / "y" / "a.json")
    with claim(out):
        assert (tmp_path / "x" / "y").is_dir()
    assert not (tmp_path / "x").exists()
    with claim(out):
        out.write_text("{}")
    assert (tmp_path / "x" / "y" / "a.json").read_text() == "{}"


def test_devices_stay_devices():
    out = OutputFile("/dev/null")
    with claim(out):
        out.write_text("x" * 100)
    assert stat.S_ISCHR(os.stat("/dev/null").st_mode)


def test_a_fifo_is_written_through(tmp_path):
    fifo = tmp_path / "pipe"
    os.mkfifo(fifo)
    got = []
    reader = threading.Thread(target=lambda: got.append(open(fifo).read()))
    reader.start()
    OutputFile(fifo).write_text("through the pipe")
    reader.join(5)
    assert got == ["through the pipe"] and stat.S_ISFIFO(fifo.stat().st_mode)


def test_a_symlink_is_followed_not_replaced(tmp_path):
    (tmp_path / "real.json").write_text("old")
    (tmp_path / "link.json").symlink_to("real.json")
    out = OutputFile(tmp_path / "link.json")
    with claim(out):
        out.write_text("new")
    assert (tmp_path / "link.json").is_symlink() and (tmp_path / "real.json").read_text() == "new"


@pytest.mark.parametrize(
    "make, message",
    [
        (lambda p: p.mkdir(), "is a directory"),
        (lambda p: None, "is not a directory"),  # parent is a file (below)
    ],
)
def test_bad_paths_fail_before_anything_runs(tmp_path, make, message):
    target = tmp_path / "out"
    make(target)
    if message == "is not a directory":
        target.write_text("a file")
        target = target / "x.json"
    with pytest.raises(CableMJError, match=message):
        OutputFile(target)


def test_a_write_failure_says_nothing_was_written():
    with pytest.raises(CableMJError, match="No space left on device.*nothing was written"):
        OutputFile("/dev/full").write_text("x")


def test_a_second_writer_gets_a_clear_error(tmp_path):
    first, second = OutputFile(tmp_path / "a.json"), OutputFile(tmp_path / "a.json")
    with claim(first):
        with pytest.raises(CableMJError, match=f"being written by another cable-mj run \\(pid {os.getpid()}\\)"):
            with claim(second):
                pass
    with claim(second):  # released
        second.write_text("{}")
    assert leftovers(tmp_path) == []


def test_cli_refuses_an_output_another_run_holds(tmp_path, capsys):
    out = OutputFile(tmp_path / "e.json")
    start = time.perf_counter()
    with claim(out):
        code = cli.main(
            [
                "evaluate",
                "--method",
                "baseline",
                "--robots",
                "3",
                "--backend",
                "twin",
                "--json",
                str(tmp_path / "e.json"),
            ]
        )
    assert code == 2 and time.perf_counter() - start < 1.0  # before any episode runs
    assert "being written by another cable-mj run" in capsys.readouterr().err
    assert not (tmp_path / "e.json").exists()


def test_stale_temp_files_are_removed_by_the_next_claim(tmp_path):
    (tmp_path / f".a.json{TEMP_INFIX}dead").write_text("half")
    (tmp_path / f".a.json{TEMP_INFIX}dir").mkdir()
    (tmp_path / f".b.json{TEMP_INFIX}other").write_text("someone else's")
    with claim(OutputFile(tmp_path / "a.json")):
        pass
    assert leftovers(tmp_path) == [f".b.json{TEMP_INFIX}other"]


# -- directories ------------------------------------------------------------------------------------


def test_directory_is_swapped_in_whole_and_keeps_what_the_caller_keeps(tmp_path):
    out = tmp_path / "study"
    out.mkdir()
    for name in ("study.json", "fig.png", "notes.txt"):
        (out / name).write_text(f"old {name}")
    d = OutputDir(out, marker="study.json")
    with claim(d):
        with d.staged(keep=lambda name: name == "notes.txt") as stage:
            (stage / "study.json").write_text("new")
            assert (out / "fig.png").read_text() == "old fig.png"  # untouched until the swap
    assert sorted(os.listdir(out)) == ["notes.txt", "study.json"]
    assert (out / "study.json").read_text() == "new" and (out / "notes.txt").read_text() == "old notes.txt"
    assert leftovers(tmp_path) == []


def test_a_failed_build_leaves_the_old_directory(tmp_path):
    out = tmp_path / "study"
    out.mkdir()
    (out / "study.json").write_text("old")
    d = OutputDir(out, marker="study.json")
    with pytest.raises(RuntimeError), claim(d), d.staged() as stage:
        (stage / "study.json").write_text("half")
        raise RuntimeError("killed")
    assert os.listdir(out) == ["study.json"] and (out / "study.json").read_text() == "old"
    assert leftovers(tmp_path) == []


def test_a_directory_of_other_files_is_refused(tmp_path):
    (tmp_path / "mine").mkdir()
    (tmp_path / "mine" / "thesis.tex").write_text("precious")
    with pytest.raises(CableMJError, match="not written by this command"):
        OutputDir(tmp_path / "mine", marker="study.json")
    with pytest.raises(CableMJError, match="current directory"):
        OutputDir(".", marker="study.json")


def test_an_interrupted_fallback_swap_is_undone(tmp_path):
    """Killed between the fallback's two renames: the old directory sits under a temp name."""
    out = tmp_path / "study"
    (tmp_path / f".study{TEMP_INFIX}old-1234").mkdir()
    (tmp_path / f".study{TEMP_INFIX}old-1234" / "study.json").write_text("old")
    with claim(OutputDir(out, marker="study.json")):
        pass
    assert (out / "study.json").read_text() == "old" and leftovers(tmp_path) == []
