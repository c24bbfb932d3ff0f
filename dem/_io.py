"""Atomic file writes: write to a temporary file beside the target, fsync, then rename."""

from __future__ import annotations

import os
import tempfile
from contextlib import contextmanager


def _tmp_beside(path):
    path = os.fspath(path)
    d = os.path.dirname(os.path.abspath(path))
    os.makedirs(d, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix="." + os.path.basename(path) + ".", suffix=".tmp", dir=d)
    os.close(fd)
    return path, tmp


@contextmanager
def _atomic(path):
    """Yield a temporary path beside ``path``; on success fsync it and rename it onto ``path``."""
    path, tmp = _tmp_beside(path)
    try:
        yield tmp
        with open(tmp, "rb+") as f:
            os.fsync(f.fileno())
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise


def atomic_write_text(path, text: str) -> None:
    """Write ``text`` to ``path`` so that readers see the old file or the new one, never half."""
    with _atomic(path) as tmp, open(tmp, "w") as f:
        f.write(text)


def atomic_write_h5(path, writer) -> None:
    """Call ``writer(h5file)`` on a temporary HDF5 file, then rename it onto ``path``."""
    import h5py

    with _atomic(path) as tmp, h5py.File(tmp, "w") as f:
        writer(f)
