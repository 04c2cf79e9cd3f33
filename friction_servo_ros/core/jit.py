# SPDX-License-Identifier: Apache-2.0
"""Compile the per-sample kernels with numba when it is installed; run them as Python otherwise.

The closed loop is a sequence of small scalar updates (one Newton solve per plant sub-step, one
law evaluation per sample). Interpreted, each costs microseconds of call overhead whether it
works on floats or numpy arrays; compiled, the whole 5 s loop takes milliseconds. The kernels
are plain Python either way, so the package still runs, only slower, without numba (e.g. on a
ROS install that lacks python3-numba).
"""
import functools
import hashlib
import importlib
from pathlib import Path
from types import ModuleType

# Imported by name, so that the module's type is the same (ModuleType) with numba and without.
_numba: ModuleType | None
try:
    _numba = importlib.import_module("numba")
except ImportError:  # pragma: no cover - exercised only where numba is missing
    _numba = None

AVAILABLE = _numba is not None
# numba's parallel range where the kernels are compiled, the built-in one where they are not
prange = _numba.prange if _numba is not None else range


@functools.cache
def _sources_digest(folder: str) -> str:
    """Return a digest of the Python sources in ``folder``."""
    digest = hashlib.sha256()
    for source in sorted(Path(folder).glob("*.py")):
        digest.update(source.name.encode() + b"\0" + source.read_bytes())
    return digest.hexdigest()


def kernel(function=None, *, parallel: bool = False):
    """Compile a numeric kernel with numba (cached on disk) when numba is available.

    ``parallel`` spreads a ``prange`` loop over the cores (independent batch entries).

    numba keys its disk cache on the kernel's own file and bytecode, not on the kernels it
    calls: after an upgrade, or an edit in a colcon workspace, a kernel whose callee changed
    would load the old machine code. So the key here also holds a digest of every source in
    the kernel's folder, and a kernel calls kernels of its own folder only (core/). Where this
    numba keeps its key elsewhere, the kernel is compiled afresh in each process instead.
    """
    if function is None:
        return lambda f: kernel(f, parallel=parallel)
    if _numba is None:
        return function
    compiled = _numba.njit(cache=True, nogil=True, parallel=parallel)(function)
    index = getattr(getattr(compiled, "_cache", None), "_cache_file", None)
    if index is None or not hasattr(index, "_source_stamp"):
        return _numba.njit(nogil=True, parallel=parallel)(function)
    folder = str(Path(function.__code__.co_filename).resolve().parent)
    index._source_stamp = (index._source_stamp, _sources_digest(folder))
    return compiled


def set_threads(count: int) -> None:
    """Set the threads of the parallel kernels called from this thread.

    One, where something else (a Dask worker per core) already uses the cores.
    """
    if _numba is not None:
        from numba import set_num_threads
        set_num_threads(count)
