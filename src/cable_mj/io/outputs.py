"""Every file cable_mj writes goes through here, so no run loses a result or destroys a file.

A command names its outputs first (:class:`OutputFile`, :class:`OutputDir`): each path is
checked before any work, and a bad one is a one-line error in a few milliseconds, not after the
compute. Then ``with claim(*outputs):`` takes an exclusive lock per output (a second run writing
the same path gets a clear error instead of silently interleaving) and removes temp files a
killed run left behind. Writing then:

- a regular file is written atomically: a temp sibling ``.NAME.tmp-XXXX``, fsync, rename over
  the path. A reader sees the old file or the new one, never half of either;
- a device, FIFO or socket (``/dev/null``, ``/dev/stdout``, a pipe) is written through, never
  replaced by a regular file; a symlink is followed, so the file it points to is updated and
  the link stays;
- a directory (the study's) is built as a temp sibling and swapped in whole (an atomic
  ``renameat2`` exchange where the kernel has it), so it never mixes two runs.

A write that fails after the compute raises :class:`CableMJError` saying nothing was written
there; commands print their summary before writing, so the result is still on the screen.
"""

from __future__ import annotations

import contextlib
import ctypes
import errno
import fcntl
import os
import secrets
import shutil
import stat
from collections.abc import Callable, Iterator
from pathlib import Path

from cable_mj.errors import CableMJError

#: Infix of every temp sibling (``.NAME.tmp-XXXX``): what a claim cleans up after a killed run.
TEMP_INFIX = ".tmp-"


def show(path) -> str:
    """A path as it goes into a one-line message (control characters escaped)."""
    text = str(path)
    return text if text.isprintable() else repr(text)


def as_path(path, what: str) -> Path:
    """``path`` as a Path, or a one-line error for what no system call accepts (a NUL byte)."""
    if "\x00" in str(path):
        raise CableMJError(f"{what} {show(path)}: a path cannot hold a NUL character")
    return Path(path)


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


def _check_parent(path: Path, what: str) -> None:
    """The nearest existing ancestor of ``path`` must be a directory we may create entries in,
    on a file system that is writable and not full."""
    ancestor = path.parent
    while not os.path.lexists(ancestor):
        ancestor = ancestor.parent
    if not ancestor.is_dir():
        raise CableMJError(f"{what} {show(path)}: {show(ancestor)} is not a directory")
    try:
        fs = os.statvfs(ancestor)
    except OSError as err:
        raise CableMJError(f"{what} {show(path)}: cannot use {show(ancestor)} ({err.strerror})") from None
    if fs.f_flag & os.ST_RDONLY:
        raise CableMJError(f"{what} {show(path)}: {show(ancestor)} is on a read-only file system")
    if not os.access(ancestor, os.W_OK | os.X_OK):
        raise CableMJError(f"{what} {show(path)}: no permission to write in {show(ancestor)}")
    if fs.f_blocks > 0 and fs.f_bavail == 0:  # /proc and other pseudo file systems report no blocks at all
        raise CableMJError(f"{what} {show(path)}: no space left on the file system of {show(ancestor)}")


class _Output:
    """What files and directories share: the path as given, the real path and the lock."""

    def __init__(self, path, what: str):
        if isinstance(path, str) and not path:
            raise CableMJError(f"{what}: the path is empty")
        self.path = as_path(path, what)
        self.what = what
        self.real = Path(os.path.realpath(self.path))  # symlinks followed: the link itself is never replaced
        self._lock_fd: int | None = None
        self._created: list[Path] = []

    @property
    def lockable(self) -> bool:
        return True

    def _temp_siblings(self) -> list[Path]:
        parent = self.real.parent
        return sorted(parent.glob(f".{self.real.name}{TEMP_INFIX}*")) if parent.is_dir() else []

    def _make_parents(self) -> None:
        missing = []
        parent = self.real.parent
        while not parent.exists():
            missing.append(parent)
            parent = parent.parent
        for directory in reversed(missing):
            try:
                directory.mkdir()
            except FileExistsError:
                continue
            except OSError as err:
                raise CableMJError(
                    f"{self.what} {show(self.path)}: cannot create {show(directory)} ({err.strerror})"
                ) from None
            self._created.append(directory)

    def acquire(self) -> None:
        """Create the parent directories, take the exclusive lock, remove stale temp siblings."""
        if not self.lockable:
            return
        self._make_parents()
        lock = self.real.parent / f".{self.real.name}.lock"
        while True:
            try:
                fd = os.open(lock, os.O_RDWR | os.O_CREAT, 0o666)
            except OSError as err:
                raise CableMJError(
                    f"{self.what} {show(self.path)}: cannot create its lock file ({err.strerror})"
                ) from None
            try:
                fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
            except BlockingIOError:
                holder = os.read(fd, 32).decode(errors="replace").strip() or "?"
                os.close(fd)
                raise CableMJError(
                    f"{self.what} {show(self.path)} is being written by another cable-mj run "
                    f"(pid {holder}); wait for it to finish or choose another path"
                ) from None
            try:  # the holder we waited for may have removed the file: lock the one at the path
                same = os.stat(lock).st_ino == os.fstat(fd).st_ino
            except FileNotFoundError:
                same = False
            if same:
                break
            os.close(fd)
        os.ftruncate(fd, 0)
        os.write(fd, str(os.getpid()).encode())
        self._lock_fd, self._lock_path = fd, lock
        self._recover()
        for stale in self._temp_siblings():
            shutil.rmtree(stale) if stale.is_dir() and not stale.is_symlink() else stale.unlink()

    def _recover(self) -> None:
        """Undo what a run killed mid-publish left (nothing to do for a file)."""

    def release(self) -> None:
        if self._lock_fd is not None:
            with contextlib.suppress(FileNotFoundError):
                self._lock_path.unlink()  # unlink while still holding it: see acquire's inode check
            os.close(self._lock_fd)
            self._lock_fd = None
        for directory in reversed(self._created):  # directories made for a run that wrote nothing
            with contextlib.suppress(OSError):
                directory.rmdir()
        self._created = []

    def _temp(self) -> Path:
        return self.real.parent / f".{self.real.name}{TEMP_INFIX}{secrets.token_hex(4)}"

    def _failed(self, err: OSError) -> CableMJError:
        reason = err.strerror or str(err)
        return CableMJError(f"could not write {self.what} {show(self.path)} ({reason}); nothing was written there")


class OutputFile(_Output):
    """One output file, checked on construction (see the module docstring)."""

    def __init__(self, path, what: str = "output", suffix: str | None = None):
        super().__init__(path, what)
        if suffix is not None and self.path.suffix != suffix:
            raise CableMJError(f"{what} {show(self.path)} must end in {suffix}")
        try:
            st = os.stat(self.path)  # through symlinks, as open() goes (/dev/stdout -> /proc/self/fd/1 -> a pipe)
        except (FileNotFoundError, NotADirectoryError):  # a new file, or a parent that is a file: see below
            st = None
        except OSError as err:
            raise CableMJError(f"{what} {show(self.path)}: {err.strerror}") from None
        self.special = st is not None and not stat.S_ISREG(st.st_mode) and not stat.S_ISDIR(st.st_mode)
        if self.special:
            self.real = self.path  # written through as named: a pipe's "real path" names no file
        if st is not None and stat.S_ISDIR(st.st_mode):
            raise CableMJError(f"{what} {show(self.path)} is a directory; give a file name")
        if self.special:
            if not os.access(self.real, os.W_OK):
                raise CableMJError(f"{what} {show(self.path)}: no permission to write it")
        else:
            _check_parent(self.real, what)
            if st is not None and not os.access(self.real, os.W_OK):
                raise CableMJError(f"{what} {show(self.path)} exists and is read-only")
        self._mode = stat.S_IMODE(st.st_mode) if st is not None and not self.special else 0o666 & ~_umask()

    @property
    def lockable(self) -> bool:
        return not self.special  # a device or pipe has no sibling to lock, and no half-file to fear

    def write_bytes(self, data: bytes) -> Path:
        if self.special:
            try:
                with open(self.real, "wb") as fh:
                    fh.write(data)
            except OSError as err:
                raise self._failed(err) from None
            return self.path
        tmp = self._temp()
        try:
            self._make_parents()
            fd = os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o600)
            with os.fdopen(fd, "wb") as fh:
                os.fchmod(fd, self._mode)
                fh.write(data)
                fh.flush()
                os.fsync(fh.fileno())
            os.replace(tmp, self.real)
            self._created = []  # the directories now hold a result
        except OSError as err:
            with contextlib.suppress(OSError):
                tmp.unlink()
            raise self._failed(err) from None
        return self.path

    def write_text(self, text: str) -> Path:
        return self.write_bytes(text.encode())

    @contextlib.contextmanager
    def staged(self) -> Iterator[Path]:
        """A path for writers that need a file name (ffmpeg, savefig); published when the block
        ends without error. It sits in a temp sibling directory, so whatever a writer leaves
        beside its own file is cleaned up with it."""
        self._make_parents()
        stage = self._temp()
        stage.mkdir()
        try:
            yield stage / self.real.name
            self.write_bytes((stage / self.real.name).read_bytes()) if self.special else self._publish_staged(
                stage / self.real.name
            )
        finally:
            shutil.rmtree(stage, ignore_errors=True)

    def _publish_staged(self, staged: Path) -> None:
        try:
            os.chmod(staged, self._mode)
            os.replace(staged, self.real)
            self._created = []
        except OSError as err:
            raise self._failed(err) from None


# -- directories ---------------------------------------------------------------------------------

_RENAME_EXCHANGE = 2
_AT_FDCWD = -100


def _exchange(a: Path, b: Path) -> bool:
    """Swap two paths atomically (Linux renameat2); False where the system cannot."""
    try:
        renameat2 = ctypes.CDLL(None, use_errno=True).renameat2
    except (AttributeError, OSError):
        return False
    if renameat2(_AT_FDCWD, os.fsencode(a), _AT_FDCWD, os.fsencode(b), _RENAME_EXCHANGE) == 0:
        return True
    code = ctypes.get_errno()
    if code in (errno.EINVAL, errno.ENOSYS, errno.ENOTSUP):
        return False
    raise OSError(code, os.strerror(code))


class OutputDir(_Output):
    """An output directory published as one unit. An existing directory must be empty or hold
    ``marker`` (it was written by the same command), so a stray ``--out`` never replaces a
    directory of someone else's files."""

    def __init__(self, path, what: str = "output directory", marker: str | None = None):
        super().__init__(path, what)
        if os.path.lexists(self.real) and not self.real.is_dir():
            raise CableMJError(f"{what} {show(self.path)} exists and is not a directory")
        cwd = Path.cwd().resolve()
        if self.real == cwd or self.real in cwd.parents:
            raise CableMJError(
                f"{what} {show(self.path)} is the current directory or holds it; choose a directory inside it"
            )
        if self.real.is_dir():
            try:
                entries = os.listdir(self.real)
            except OSError as err:
                raise CableMJError(f"{what} {show(self.path)}: {err.strerror}") from None
            if entries and marker is not None and marker not in entries:
                raise CableMJError(
                    f"{what} {show(self.path)} exists and was not written by this command "
                    f"(no {marker}); choose a new or empty directory"
                )
        _check_parent(self.real, what)

    def _old(self) -> Path:
        return self.real.parent / f".{self.real.name}{TEMP_INFIX}old-{secrets.token_hex(4)}"

    def _recover(self) -> None:
        """A run killed between the two renames of the fallback swap left the old directory
        under a temp name and none at the path: put it back."""
        if not self.real.exists():
            old = sorted(self.real.parent.glob(f".{self.real.name}{TEMP_INFIX}old-*"))
            if old:
                old[-1].rename(self.real)

    @contextlib.contextmanager
    def staged(self, keep: Callable[[str], bool] = lambda name: False) -> Iterator[Path]:
        """A temp sibling directory to build the output in, swapped in when the block ends
        without error. Entries of the old directory for which ``keep(name)`` is true and that
        the new one lacks are carried over (hard links, so the old directory stays intact
        until the swap)."""
        self._make_parents()
        stage = self._temp()
        stage.mkdir()
        try:
            yield stage
            self._carry_over(stage, keep)
            try:
                self._swap(stage)
            except OSError as err:
                raise self._failed(err) from None
        finally:
            shutil.rmtree(stage, ignore_errors=True)

    def _carry_over(self, stage: Path, keep: Callable[[str], bool]) -> None:
        if not self.real.is_dir():
            return
        for entry in sorted(self.real.iterdir()):
            target = stage / entry.name
            if not keep(entry.name) or os.path.lexists(target):
                continue
            if entry.is_dir() and not entry.is_symlink():
                shutil.copytree(entry, target, symlinks=True, copy_function=_link_or_copy)
            else:
                _link_or_copy(entry, target)

    def _swap(self, stage: Path) -> None:
        os.chmod(stage, 0o777 & ~_umask())
        if not self.real.exists():
            os.rename(stage, self.real)
        elif not _exchange(stage, self.real):  # fallback: two renames, undone by _recover if killed between
            old = self._old()
            os.rename(self.real, old)
            os.rename(stage, self.real)
            shutil.rmtree(old, ignore_errors=True)
        self._created = []


def _link_or_copy(src, dst) -> None:
    try:
        os.link(src, dst, follow_symlinks=False)
    except OSError:
        shutil.copy2(src, dst, follow_symlinks=False)


@contextlib.contextmanager
def claim(*outputs: _Output | None) -> Iterator[None]:
    """Hold every given output's lock for the block (``None`` entries are skipped)."""
    held = []
    try:
        for out in outputs:
            if out is not None:
                out.acquire()
                held.append(out)
        yield
    finally:
        for out in reversed(held):
            out.release()


def as_output(out, what: str) -> OutputFile:
    """``out`` as an :class:`OutputFile` (commands pass claimed ones, library callers paths)."""
    return out if isinstance(out, OutputFile) else OutputFile(out, what)


def path_of(out):
    return out.path if isinstance(out, OutputFile) else out
