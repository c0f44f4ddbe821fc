"""frankctl: 4th-order PFL control of spring-legged hoppers (FRANK), in simulation and on hardware."""
import hashlib as _hashlib
import os as _os
from pathlib import Path as _Path

__version__ = "0.1.0"


def _numba_cache_dir() -> str:
    # numba's on-disk cache is keyed per source file and misses changes in the functions a
    # cached function calls from other modules; keying the directory on every compiled
    # source keeps stale machine code from ever running.
    root = _Path(__file__).resolve().parent
    h = _hashlib.sha256()
    for path in sorted(root.rglob("*.py")):
        if "cli" in path.parts or "report" in path.parts:
            continue
        h.update(path.relative_to(root).as_posix().encode())
        h.update(path.read_bytes())
    base = _Path(_os.environ.get("XDG_CACHE_HOME", _Path.home() / ".cache")) / "frankctl" / "numba"
    return str(base / h.hexdigest()[:16])


_os.environ.setdefault("NUMBA_CACHE_DIR", _numba_cache_dir())
