"""Reading the files users hand to cable_mj: anything unreadable is a one-line error naming the file.

Every reader of a user-given file (targets, controllers, Q-tables, checkpoints) goes through
these, so a directory, a missing or unreadable file, bytes that are not UTF-8, JSON nested
deeper than Python's parser can follow, or a truncated ``.npz`` all end the same way: a
:class:`CableMJError` that says which file and what is wrong with it.
"""

from __future__ import annotations

import json

import numpy as np

from cable_mj.errors import CableMJError
from cable_mj.io.outputs import as_path, show

#: Larger inputs are refused: the biggest file cable_mj writes (a study.json) is ~1 MB, and a
#: device such as /dev/zero would otherwise be read until memory runs out.
MAX_BYTES = 64 * 2**20


def read_bytes(path, what: str) -> bytes:
    path = as_path(path, what)
    try:
        with open(path, "rb") as fh:
            data = fh.read(MAX_BYTES + 1)
    except FileNotFoundError:
        raise CableMJError(f"{what} not found: {show(path)}") from None
    except IsADirectoryError:
        raise CableMJError(f"{what} {show(path)} is a directory, not a file") from None
    except OSError as err:
        raise CableMJError(f"{what} {show(path)} cannot be read ({err.strerror or err})") from None
    if len(data) > MAX_BYTES:
        raise CableMJError(f"{what} {show(path)} is larger than {MAX_BYTES // 2**20} MB; not a cable_mj file")
    return data


def read_text(path, what: str) -> str:
    data = read_bytes(path, what)
    try:
        return data.decode("utf-8")
    except UnicodeDecodeError as err:
        raise CableMJError(
            f"{what} {show(path)} is not UTF-8 text (byte 0x{data[err.start]:02x} at offset {err.start})"
        ) from None


def read_json(path, what: str):
    text = read_text(path, what)
    try:
        return json.loads(text)
    except json.JSONDecodeError as err:
        raise CableMJError(
            f"{what} {show(path)} is not valid JSON ({err.msg} at line {err.lineno} column {err.colno})"
        ) from None
    except RecursionError:
        raise CableMJError(f"{what} {show(path)} is JSON nested too deeply to be a cable_mj file") from None


def read_npz(path, what: str, keys: tuple[str, ...]) -> dict[str, np.ndarray]:
    """The named arrays of an ``.npz`` (no pickles), read in full, or a one-line error."""
    path = as_path(path, what)
    if path.is_dir():
        raise CableMJError(f"{what} {show(path)} is a directory, not a file")
    try:
        with np.load(path, allow_pickle=False) as data:
            found = {k: data[k] for k in keys if k in data.files}
    except FileNotFoundError:
        raise CableMJError(f"{what} not found: {show(path)}") from None
    except ValueError as err:
        if "pickle" not in str(err):
            raise CableMJError(
                f"{what} {show(path)} is truncated or corrupt ({' '.join(str(err).split())[:160]})"
            ) from None
        raise CableMJError(
            f"{what} {show(path)} is truncated or corrupt (not an npz archive of arrays; cable_mj "
            "never unpickles a file, which could run code)"
        ) from None
    except Exception as err:  # noqa: BLE001 - numpy reports damaged bytes in a dozen ways (BadZipFile,
        # EOFError, zlib.error, SyntaxError and tokenize.TokenError from the header, ...): all mean "corrupt"
        raise CableMJError(
            f"{what} {show(path)} is truncated or corrupt ({type(err).__name__}: {' '.join(str(err).split())[:160]})"
        ) from None
    missing = [k for k in keys if k not in found]
    if missing:
        raise CableMJError(f"{what} {show(path)} lacks {', '.join(missing)}; not a cable_mj file")
    return found
