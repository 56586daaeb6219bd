"""Floor 1: pure physics functions over arrays (no Gymnasium, no I/O).

The kernels are compiled by numba with ``cache=True``. numba's cache checks only the source file
of each compiled function, not the files of the functions it calls, so after an edit of one
kernel module the others could load stale machine code. On first import, a digest of every
kernel source of the package (``KERNEL_SOURCES``: the files whose functions numba compiles, and
the constants they read) is compared with the one stored beside the caches; when it differs, the
package's numba cache files are removed (so everything recompiles once). Editing any other file
(the envs, the CLI, rendering) keeps the caches. Nothing happens in an unchanged or read-only
install.
"""

import hashlib
from pathlib import Path

_PACKAGE = Path(__file__).resolve().parent.parent
# the compiled floors: every numba kernel lives in these files, and reads no other module's globals
KERNEL_SOURCES = ("physics/*.py", "control/*.py", "sim.py", "envs/_kernels.py")


def _refresh_numba_cache() -> None:
    sources = sorted({p for pattern in KERNEL_SOURCES for p in _PACKAGE.glob(pattern)})
    try:
        digest = hashlib.sha256(b"".join(p.read_bytes() for p in sources)).hexdigest()
        stamp = _PACKAGE / "__pycache__" / "numba-sources.sha256"
        if stamp.exists() and stamp.read_text() == digest:
            return
        for cache in _PACKAGE.rglob("__pycache__/*.nb[ic]"):
            cache.unlink(missing_ok=True)
        stamp.parent.mkdir(exist_ok=True)
        stamp.write_text(digest)
    except OSError:  # read-only install: the caches cannot be stale
        pass


_refresh_numba_cache()
