"""A tool's output file, written whole or not at all (``companion log replay``, ``convert``), and its output
folder (``export``, ``plot``).

The file is written beside its final name as ``.NAME.partial`` and renamed when complete; on any failure it is
deleted, so a failed replay never leaves a plausible-looking truncated log behind. An output that names one of
the inputs (the same file, through a link too) or a folder is refused before anything is opened: ``--out`` equal to
the input would otherwise destroy the flight being read.
"""

from __future__ import annotations

import contextlib
import os
from collections.abc import Iterator
from pathlib import Path
from typing import IO

from companion.errors import CompanionError


class OutputError(CompanionError):
    """An output path that cannot be written as asked."""


def check_output(out: Path, *inputs: Path) -> None:
    """Refuse an output that is a folder, lies in no folder, or is one of ``inputs``."""
    if out.is_dir():
        raise OutputError(f"--out {out}: is a folder (give the new file's name)")
    parent = out.parent
    if not parent.is_dir():
        raise OutputError(f"--out {out}: no folder {parent}" if not parent.exists() else
                          f"--out {out}: {parent} is not a folder")
    for src in inputs:
        with contextlib.suppress(OSError):
            if out.exists() and os.path.samefile(out, src):
                raise OutputError(f"--out {out}: is the input {src}; it would be overwritten (choose another name)")


def output_folder(out: Path) -> Path:
    """The folder ``out`` for a tool's tables or figures, made if missing (an existing file there is refused)."""
    if out.exists() and not out.is_dir():
        raise OutputError(f"--out {out}: is a file, not a folder")
    out.mkdir(parents=True, exist_ok=True)
    return out


@contextlib.contextmanager
def new_file(out: Path | str, *inputs: Path | str) -> Iterator[IO[bytes]]:
    """Open ``out`` for writing, whole or not at all (see the module's docstring)."""
    out = Path(out)
    check_output(out, *(Path(p) for p in inputs))
    partial = out.with_name(f".{out.name}.partial")
    f = open(partial, "wb")  # noqa: SIM115 (closed below, before the rename)
    try:
        yield f
        f.close()
        os.replace(partial, out)
    except BaseException:
        f.close()
        with contextlib.suppress(OSError):
            partial.unlink()
        raise
