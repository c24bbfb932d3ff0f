"""Atomic file writes: write to a temporary file beside the target, fsync, then rename.

Without ``durable`` the fsync is left to the caller (:func:`fsync_paths`, e.g. a run's
snapshots all at once before its next checkpoint): the rename alone keeps a reader from seeing
half a file when the process dies, the fsync only guards against a crash of the machine.
"""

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
def _atomic(path, durable=True):
    """Yield a temporary path beside ``path``; on success fsync it (``durable``) and rename it
    onto ``path``."""
    path, tmp = _tmp_beside(path)
    try:
        yield tmp
        if durable:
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


def atomic_write_h5(path, writer, *, durable=True) -> None:
    """Call ``writer(h5file)`` on a temporary HDF5 file, then rename it onto ``path`` (fsynced
    first unless ``durable`` is False: then see :func:`fsync_paths`)."""
    import h5py

    with _atomic(path, durable) as tmp, h5py.File(tmp, "w") as f:
        writer(f)


def fsync_paths(paths) -> None:
    """fsync each file of ``paths`` (written with ``durable=False``): at once, most of them are
    on disk already, and the lot costs less than one fsync each as it is written (~3 ms a
    snapshot file, 7000 of them in a 14 d_s set)."""
    for p in paths:
        fd = os.open(p, os.O_RDONLY)
        try:
            os.fsync(fd)
        finally:
            os.close(fd)
