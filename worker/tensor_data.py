"""A split as the training loop's tensors: held in memory when small, otherwise read from the cache per batch.

A split (:class:`worker.datasets.SplitArrays`) is rows of a memory-mapped pool. :class:`TensorData`
serves batches of it in one of two ways, with the same tensors either way (bit for bit):

- **dense**, when the split's float32 images and int64 masks fit in what is left of a budget
  (:data:`DENSE_MAX_BYTES`, shared by the splits built together: :func:`tensor_splits`): the
  whole split is read once, normalised, and each batch is an ``index_select`` of it. The
  synthetic dataset's splits (3,000 images: about 130 MiB for train and validation at 64 px)
  stay on this path, and so do the real-size dataset's at 46 px (about 226 MiB);
- **per batch** otherwise: each batch's rows are read from the cache file with ``os.preadv``
  into a buffer reused from batch to batch (:class:`worker.datasets.rows.RowReader`), then
  normalised (:func:`normalize_images`) and the uint8 masks widened to int64. Memory is the
  buffer (a batch of uint8 rows) and the batch's own tensors, whatever the dataset's size.

Why ``preadv`` and not indexing the mapping: every page of a mapping a process touches counts in its
resident memory (``RssFile``), and random batches touch the whole pool within the first epoch, so
VmRSS would grow through that epoch by the pool's size. Read with ``preadv``, the rows come from the
page cache and nothing is mapped: RSS stays flat (``tests/worker/test_tensor_data.py`` measures
RssAnon and RssFile over a 300 MB pool). A row is 6 KiB (46 px) to 12 KiB (64 px): a batch of 64 is
at most 64 system calls, about 1 ms of CPU time at 64 px (against 0.3 ms for the dense path's
``index_select``, measured on this project's 2-core host) in a training step of 70 ms or more;
``benchmarks.bench_dataset`` compares the first epoch with ``affnas bench-train``'s bare loop. Indexing
the mapping directly costs about the same CPU time as the dense path, but grows RSS as said above.

So a worker holds at most :data:`DENSE_MAX_BYTES` of dense split per prepared (train, validation) pair,
and :data:`worker.training.PREPARED_CACHE_SIZE` pairs: bounded by constants, not by the dataset.
"""

from __future__ import annotations

import numpy as np
import torch

from worker.datasets import SplitArrays
from worker.datasets.rows import RowReader

__all__ = ["DENSE_MAX_BYTES", "TensorData", "dense_bytes", "normalize_images", "tensor_splits"]

DENSE_MAX_BYTES = 256 << 20
"""Float32 images plus int64 masks that the splits built together (:func:`tensor_splits`) may hold in memory;
a split that does not fit in what the ones before it left is read per batch."""


def normalize_images(images: torch.Tensor) -> torch.Tensor:
    """uint8 RGB → float32 in [-1, 1] (the network's input convention; the ONNX model expects it too)."""
    return images.to(torch.float32).mul_(1 / 127.5).sub_(1.0)


def dense_bytes(split: SplitArrays) -> int:
    """Bytes of ``split`` held dense: float32 images and int64 masks."""
    image_values = int(np.prod(split.source_images.shape[1:], dtype=np.int64))
    mask_values = int(np.prod(split.source_masks.shape[1:], dtype=np.int64))
    return len(split) * (image_values * 4 + mask_values * 8)


class TensorData:
    """One split's batches: channels_last NCHW float32 images in [-1, 1] and int64 masks (see the module).

    Held dense when :func:`dense_bytes` of the split is at most ``dense_max_bytes`` (default
    :data:`DENSE_MAX_BYTES`, read when called), otherwise read per batch from the split's source arrays.
    Not for concurrent use from several threads (the per-batch path reuses its buffers).
    """

    def __init__(self, split: SplitArrays, dense_max_bytes: int | None = None) -> None:
        cap = DENSE_MAX_BYTES if dense_max_bytes is None else dense_max_bytes
        self._n = len(split)
        self._rows = split.row_index()
        self.mask_shape: tuple[int, ...] = tuple(split.source_masks.shape[1:])
        self._image_reader = RowReader(split.source_images)
        self._mask_reader = RowReader(split.source_masks)
        self.dense = dense_bytes(split) <= cap
        self._images: torch.Tensor | None = None
        self._masks: torch.Tensor | None = None
        self._image_buffer = np.empty((0, *self._image_reader.row_shape), self._image_reader.dtype)
        self._mask_buffer = np.empty((0, *self._mask_reader.row_shape), self._mask_reader.dtype)
        if self.dense:
            images, masks = self._read(self._rows, fresh=True)
            self._images = normalize_images(torch.from_numpy(images))
            self._masks = torch.from_numpy(masks).to(torch.int64)

    def __len__(self) -> int:
        return self._n

    @property
    def held_bytes(self) -> int:
        """Bytes of the split this object holds in memory (the dense tensors, or the per-batch buffers)."""
        if self._images is not None and self._masks is not None:
            return self._images.nbytes + self._masks.nbytes
        return self._image_buffer.nbytes + self._mask_buffer.nbytes

    @property
    def pixels(self) -> int:
        """Mask pixels in the split (what a per-pixel loss summed over it is divided by)."""
        return self._n * int(np.prod(self.mask_shape, dtype=np.int64))

    def _read(self, rows: np.ndarray, fresh: bool = False) -> tuple[np.ndarray, np.ndarray]:
        """Images and masks of source ``rows``: into new arrays, or into the reused buffers (grown as needed)."""
        n = len(rows)
        if fresh:
            images = np.empty((n, *self._image_reader.row_shape), self._image_reader.dtype)
            masks = np.empty((n, *self._mask_reader.row_shape), self._mask_reader.dtype)
        else:
            if len(self._image_buffer) < n:
                self._image_buffer = np.empty((n, *self._image_reader.row_shape), self._image_reader.dtype)
                self._mask_buffer = np.empty((n, *self._mask_reader.row_shape), self._mask_reader.dtype)
            images, masks = self._image_buffer, self._mask_buffer
        return self._image_reader.read(rows, images), self._mask_reader.read(rows, masks)

    def batch(self, index: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """Images as a channels_last NCHW view and int64 masks, for the given sample indices (new tensors)."""
        if self._images is not None and self._masks is not None:
            x = torch.index_select(self._images, 0, index)
            return x.permute(0, 3, 1, 2), torch.index_select(self._masks, 0, index)
        positions = index.numpy() if index.dtype == torch.int64 else index.to(torch.int64).numpy()
        if len(positions) and (int(positions.min()) < 0 or int(positions.max()) >= self._n):
            raise IndexError(f"sample index out of range 0..{self._n - 1}")
        images, masks = self._read(self._rows[positions])
        x = normalize_images(torch.from_numpy(images))  # a new tensor: the buffer is reused by the next batch
        return x.permute(0, 3, 1, 2), torch.from_numpy(masks).to(torch.int64)

    def targets(self) -> np.ndarray:
        """Every mask of the split, in order, as a new uint8 ``N x m x m`` array (for confusion matrices)."""
        if self._masks is not None:
            return self._masks.to(torch.uint8).numpy()
        return self._read(self._rows, fresh=True)[1]


def tensor_splits(*splits: SplitArrays, dense_max_bytes: int | None = None) -> list[TensorData]:
    """:class:`TensorData` of each split, in order, sharing one budget for dense splits (default
    :data:`DENSE_MAX_BYTES`): a split is held dense when it fits in what the splits before it left."""
    left = DENSE_MAX_BYTES if dense_max_bytes is None else dense_max_bytes
    data = []
    for split in splits:
        item = TensorData(split, dense_max_bytes=left)
        if item.dense:
            left -= dense_bytes(split)
        data.append(item)
    return data

