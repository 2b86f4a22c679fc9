"""Primitives both packages use: atomic files, the cell list, the outline of a pile of disks, Dask
clients, the numba threading layer, reused per-thread work buffers.

Dependencies run one way: the engine (``cdem_engine``) writes run folders and uses these; the
post-processor reads any cdem2D folder and never imports the engine.
"""
