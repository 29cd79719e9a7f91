"""Rows of a cached array, read by index into a buffer the caller owns, without mapping the file's pages.

A training process reads a split's rows batch by batch (:class:`worker.tensor_data.TensorData`).
The cached pools are memory-mapped (``np.load(mmap_mode="r")``), and indexing the mapping would
work, but every page it touches is then counted in the process's resident memory (``RssFile``
in ``/proc/self/status``): random batches fault in the whole pool within the first epoch, so a
worker's VmRSS would grow through that epoch by the size of the pool, linearly with the dataset.
The kernel could reclaim those pages, but they count against the worker's memory all the same.
:class:`RowReader` reads the rows with ``os.preadv`` from the mapped file instead, straight
into the caller's buffer: the page cache serves them, and nothing is mapped into the process,
so its RSS does not grow with what it reads. Runs of consecutive rows (a validation pass reads
its rows in order) are read with one call each.

An array that is not a view of a file mapping (a plain in-memory array, as tests pass) is read
with ``np.take`` into the same buffer.
"""

from __future__ import annotations

import mmap
import os
import weakref

import numpy as np

__all__ = ["RowReader", "file_position"]


def file_position(array: np.ndarray) -> tuple[str, int] | None:
    """(file name, byte offset of ``array``'s first element) when ``array`` is a C-contiguous view of a file
    mapping made by ``np.memmap`` (or ``np.load(mmap_mode=...)``); else ``None``.

    The offset is computed from the data pointers (a slice of a memmap keeps its parent's ``offset``
    attribute, which is then not its own).
    """
    if not isinstance(array, np.memmap) or not array.flags.c_contiguous:
        return None
    root: np.ndarray = array
    while isinstance(root.base, np.memmap):
        root = root.base
    if not isinstance(root, np.memmap) or not isinstance(root.base, mmap.mmap) or root.filename is None:
        return None
    return str(root.filename), int(root.offset) + (array.ctypes.data - root.ctypes.data)


class RowReader:
    """Reads rows ``index`` of ``array`` (C-contiguous, rows along axis 0) into ``out``.

    A memory-mapped array is read with ``os.preadv`` on its file, opened once and closed with the
    reader; anything else is gathered with ``np.take``. The array's shape and dtype are fixed at
    construction; the file must not be rewritten meanwhile (cached pools never are: a cache
    directory is renamed into place complete, and an unlinked file stays readable by its descriptor).
    """

    def __init__(self, array: np.ndarray) -> None:
        self.row_shape: tuple[int, ...] = tuple(array.shape[1:])
        self.dtype = array.dtype
        self.n_rows = int(array.shape[0])
        self.row_bytes = int(np.prod(self.row_shape, dtype=np.int64)) * array.dtype.itemsize
        position = file_position(array)
        self._array: np.ndarray | None = array if position is None else None
        self._fd = -1
        self._offset = 0
        if position is not None:
            self._fd = os.open(position[0], os.O_RDONLY | getattr(os, "O_CLOEXEC", 0))
            self._offset = position[1]
            weakref.finalize(self, os.close, self._fd)

    @property
    def reads_file(self) -> bool:
        """True when rows come from the file with ``os.preadv`` (not from a mapping or memory)."""
        return self._fd >= 0

    def read(self, index: np.ndarray, out: np.ndarray) -> np.ndarray:
        """Rows ``index`` (1-D integers, in that order) into ``out[:len(index)]``; returns that view."""
        index = np.asarray(index, dtype=np.int64)
        n = len(index)
        if out.dtype != self.dtype or tuple(out.shape[1:]) != self.row_shape or len(out) < n \
                or not out.flags.c_contiguous:
            raise ValueError(f"buffer {out.dtype} {out.shape} cannot hold {n} rows of {self.dtype} {self.row_shape}")
        if n and (int(index.min()) < 0 or int(index.max()) >= self.n_rows):
            raise IndexError(f"row index out of range 0..{self.n_rows - 1}")
        view = out[:n]
        if self._array is not None:
            np.take(self._array, index, axis=0, out=view)
            return view
        buffer = view.reshape(-1).view(np.uint8).data  # a view: ``out`` is C-contiguous
        starts = np.flatnonzero(np.diff(index, prepend=-2) != 1)  # the first row of each run of consecutive rows
        ends = np.append(starts[1:], n)
        for first, end in zip(starts.tolist(), ends.tolist(), strict=True):
            self._pread(buffer[first * self.row_bytes : end * self.row_bytes],
                        self._offset + int(index[first]) * self.row_bytes)
        return view

    def _pread(self, target: memoryview, offset: int) -> None:
        done = 0
        while done < len(target):
            got = os.preadv(self._fd, [target[done:]], offset + done)
            if got <= 0:
                raise OSError(f"short read: {done} of {len(target)} bytes at offset {offset}")
            done += got
