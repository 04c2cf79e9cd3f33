# SPDX-License-Identifier: Apache-2.0
"""Compile the per-sample kernels with numba when it is installed; run them as Python otherwise.

The closed loop is a sequence of small scalar updates (one Newton solve per plant sub-step, one
law evaluation per sample). Interpreted, each costs microseconds of call overhead whether it
works on floats or numpy arrays; compiled, the whole 5 s loop takes milliseconds. The kernels
are plain Python either way, so the package still runs, only slower, without numba (e.g. on a
ROS install that lacks python3-numba).
"""
import importlib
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


def kernel(function=None, *, parallel: bool = False):
    """Compile a numeric kernel with numba (cached on disk) when numba is available.

    ``parallel`` spreads a ``prange`` loop over the cores (independent batch entries).
    """
    if function is None:
        return lambda f: kernel(f, parallel=parallel)
    if _numba is None:
        return function
    return _numba.njit(cache=True, nogil=True, parallel=parallel)(function)


def set_threads(count: int) -> None:
    """Set the threads of the parallel kernels called from this thread.

    One, where something else (a Dask worker per core) already uses the cores.
    """
    if _numba is not None:
        from numba import set_num_threads
        set_num_threads(count)
