"""Per-thread work buffers reused from call to call.

Fresh memory costs a page fault per page when first written; a hot path that needs a large
temporary on every call (reading a file, sorting a million elements) takes it from here instead.
Buffers larger than :data:`SCRATCH_MAX_BYTES` are not kept, so a long-lived process holds no
buffer the size of the largest job it ever ran.
"""

from __future__ import annotations

import threading

import numpy as np

#: buffers up to this many bytes are kept for the next call (one per thread and dtype)
SCRATCH_MAX_BYTES = 64 << 20

_local = threading.local()


def scratch(shape: int | tuple[int, ...], dtype=np.float64) -> np.ndarray:
    """An uninitialised C-contiguous array of ``shape`` and ``dtype``: a view of this thread's reused
    buffer, valid until the thread asks for the next scratch array of that dtype (a fresh array when
    it is larger than SCRATCH_MAX_BYTES)."""
    dtype = np.dtype(dtype)
    shape = (shape,) if isinstance(shape, int) else tuple(shape)
    size = int(np.prod(shape, dtype=np.int64))
    if size * dtype.itemsize > SCRATCH_MAX_BYTES:
        return np.empty(shape, dtype)
    buffers = _local.__dict__.setdefault("buffers", {})
    buf = buffers.get(dtype)
    if buf is None or buf.size < size:
        # grow geometrically (within the cap) so a slowly growing run does not reallocate each call
        grown = max(size, min(2 * (0 if buf is None else buf.size), SCRATCH_MAX_BYTES // dtype.itemsize))
        buf = buffers[dtype] = np.empty(grown, dtype)
    return buf[:size].reshape(shape)
