"""Our C kernels of the ROCKET family: built, checked against sktime, and run on threads.

Each kernel (``minirocket.c``, ``rocket.c``, ``multirocket.c``) is compiled with the system
C compiler on first use into SKILLBANK_CACHE_DIR (default ~/.cache/skillbank), keyed by its
source, the flags and the CPU; where nothing can compile it, the caller uses sktime's
kernel instead (same features, slower) and a warning says so.

sktime's kernels are compiled by numba with fastmath, so their arithmetic is what LLVM
made of the Python on this CPU (ROCKET's sums are vectorised across taps, MULTIROCKET's
divisions become multiplications by a reciprocal); the C kernels repeat that, which
``verified`` checks once per machine on a small random panel before a kernel is trusted.
"""

from __future__ import annotations

import ctypes
import hashlib
import os
import shutil
import subprocess
import tempfile
import warnings
from collections.abc import Callable
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import numpy as np

FLAGS = ("-O3", "-march=native", "-fPIC", "-shared", "-std=c99")  # no -ffast-math: the order of additions is the result


def cache_dir() -> Path:
    return Path(os.environ.get("SKILLBANK_CACHE_DIR") or Path.home() / ".cache" / "skillbank")


def _cpu() -> str:
    from llvmlite.binding import get_host_cpu_features, get_host_cpu_name

    return f"{get_host_cpu_name()} {get_host_cpu_features().flatten()}"


def library(source: Path, what: str, defines: tuple[str, ...] = (), stacklevel: int = 4) -> ctypes.CDLL | None:
    """``source`` compiled (once per source, flags and CPU), or None with a warning that
    ``what`` comes from sktime's slower kernel. ``defines``: macros to build it with (the
    tests build the portable path of a kernel with them)."""
    compiler = shutil.which(os.environ.get("CC", "cc"))
    flags = FLAGS + tuple(f"-D{name}" for name in defines)
    digest = hashlib.sha256(source.read_bytes() + " ".join(flags).encode() + _cpu().encode()).hexdigest()[:16]
    built = cache_dir() / f"{source.stem}-{digest}.so"
    if not built.exists():
        if compiler is None:
            warnings.warn(f"no C compiler (cc): {what} come from sktime's slower kernel", stacklevel=stacklevel)
            return None
        built.parent.mkdir(parents=True, exist_ok=True)
        with tempfile.TemporaryDirectory(dir=built.parent) as tmp:
            fresh = Path(tmp) / built.name
            done = subprocess.run([compiler, *flags, "-o", str(fresh), str(source)], capture_output=True, text=True)
            if done.returncode != 0:
                warnings.warn(
                    f"{compiler} could not build {source.name}: {done.stderr.strip()[:500]}; "
                    f"{what} come from sktime's slower kernel",
                    stacklevel=stacklevel,
                )
                return None
            os.replace(fresh, built)  # atomic: another process never loads half a file
    return ctypes.CDLL(str(built))


def verified(lib: ctypes.CDLL, name: str, check: Callable[[], bool], what: str, stacklevel: int = 4) -> bool:
    """Whether ``check()`` (our kernel's features equal sktime's on a small panel) held on
    this machine: run once for this build of the kernel and these versions of numba and
    sktime, the answer kept beside the library."""
    import numba
    import sktime

    key = hashlib.sha256(f"{lib._name} {numba.__version__} {sktime.__version__}".encode()).hexdigest()[:16]
    marker = cache_dir() / f"{name}-{key}.checked"
    if marker.exists():
        same = marker.read_text().strip() == "same"
    else:
        same = bool(check())
        marker.parent.mkdir(parents=True, exist_ok=True)
        fresh = marker.with_name(f"{marker.name}.{os.getpid()}")
        fresh.write_text("same\n" if same else "different\n")
        os.replace(fresh, marker)  # atomic, as the library
    if not same:
        warnings.warn(
            f"our {name} kernel does not give sktime's features on this machine: "
            f"{what} come from sktime's slower kernel",
            stacklevel=stacklevel,
        )
    return same


# the argument types of a kernel's C signature, one letter each
ARGUMENT_TYPES = {"p": ctypes.c_void_p, "i": ctypes.c_int, "l": ctypes.c_int64}


def bind(lib: ctypes.CDLL, function: str, signature: str) -> Callable[..., int]:
    """The C function ``int function(...)`` of a built kernel as a Python function whose
    arguments are declared by ``signature``, one letter each ("p" a pointer, "i" an int,
    "l" an int64_t; spaces group them), and which takes numpy arrays for the pointers (their data, not copied:
    the caller passes C-contiguous arrays of the dtypes the C side reads)."""
    c_function = getattr(lib, function)
    c_function.restype = ctypes.c_int
    c_function.argtypes = [ARGUMENT_TYPES[letter] for letter in signature.replace(" ", "")]

    def call(*arguments) -> int:
        return c_function(*(a.ctypes.data if isinstance(a, np.ndarray) else a for a in arguments))

    return call


def checked_kernel(
    source: Path, what: str, name: str, function: str, signature: str, same_as_sktime: Callable
) -> Callable | None:
    """A kernel built, its ``function`` bound (``bind``) and checked against sktime on this
    machine (``same_as_sktime(kernel)``), or None with a warning where it cannot be built or
    gives other features: the caller then uses sktime's."""
    lib = library(source, what, stacklevel=5)
    if lib is None:
        return None
    kernel = bind(lib, function, signature)
    return kernel if verified(lib, name, lambda: same_as_sktime(kernel), what, stacklevel=5) else None


MIN_SERIES_PER_THREAD = 8  # a thread for fewer series costs more than it saves
CHUNKS_PER_THREAD = 8


def run_on_threads(run: Callable[[int, int], int], n_series: int, n_jobs: int, name: str) -> None:
    """``run(first, last)`` on ``n_jobs`` threads sharing the series (ctypes lets go of the
    GIL, so they run in parallel); a non-zero return is a failed allocation. The series go
    in chunks, several per thread, taken by whichever thread is free: on a machine shared
    with other work, a thread slowed by it takes fewer instead of the others waiting for
    it. Chunks start at multiples of 8 series, so no two threads write one cache line of
    a feature's values laid side by side (``order="F"``)."""
    threads = max(1, min(n_jobs, n_series // MIN_SERIES_PER_THREAD))
    if threads == 1:
        codes = [run(0, n_series)]
    else:
        size = 8 * -(-n_series // (8 * CHUNKS_PER_THREAD * threads))
        edges = [*range(0, n_series, size), n_series]
        with ThreadPoolExecutor(threads) as pool:
            codes = list(pool.map(lambda bounds: run(*bounds), zip(edges[:-1], edges[1:])))
    if any(codes):
        raise MemoryError(f"the {name} kernel could not allocate its work space")
