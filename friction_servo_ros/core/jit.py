"""Compile the per-sample kernels with numba when it is installed; run them as Python otherwise.

The closed loop is a sequence of small scalar updates (one Newton solve per plant sub-step, one
law evaluation per sample). Interpreted, each costs microseconds of call overhead whether it
works on floats or numpy arrays; compiled, the whole 5 s loop takes milliseconds. The kernels
are plain Python either way, so the package still runs, only slower, without numba (e.g. on a
ROS install that lacks python3-numba).
"""
try:
    from numba import njit as _njit
    from numba import prange
except ImportError:  # pragma: no cover - exercised only where numba is missing
    # the plain-Python stand-ins of numba's names, which mypy sees as numba's types
    _njit = None  # type: ignore[assignment]
    prange = range  # type: ignore[misc]

AVAILABLE = _njit is not None


def kernel(function=None, *, parallel: bool = False):
    """Decorator for a numeric kernel: numba-compiled (cached on disk) when available.

    ``parallel`` spreads a ``prange`` loop over the cores (independent batch entries).
    """
    if function is None:
        return lambda f: kernel(f, parallel=parallel)
    if _njit is None:
        return function
    return _njit(cache=True, nogil=True, parallel=parallel)(function)


def set_threads(count: int) -> None:
    """Threads of the parallel kernels called from this thread: one where something else
    (a Dask worker per core) already uses the cores.
    """
    if _njit is not None:
        from numba import set_num_threads
        set_num_threads(count)
