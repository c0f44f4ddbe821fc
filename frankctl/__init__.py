"""frankctl: 4th-order PFL control of spring-legged hoppers (FRANK), in simulation and on hardware."""
import hashlib as _hashlib
import os as _os
from pathlib import Path as _Path

__version__ = "0.1.0"


# Modules whose constants are frozen into compiled code although they compile nothing themselves.
_CONSTANT_MODULES = ("params.py", "layout.py")


def _numba_cache_dir() -> str:
    # numba's on-disk cache is keyed per source file and misses changes in the functions a
    # cached function calls from other modules; keying the directory on every source that
    # compiles (or feeds constants to compiled code) keeps stale machine code from ever running,
    # while edits to the CLI, reports or sweeps do not force a recompile.
    root = _Path(__file__).resolve().parent
    h = _hashlib.sha256()
    for path in sorted(root.rglob("*.py")):
        rel = path.relative_to(root).as_posix()
        text = path.read_bytes()
        if rel in _CONSTANT_MODULES or b"njit" in text:
            h.update(rel.encode())
            h.update(text)
    base = _Path(_os.environ.get("XDG_CACHE_HOME", _Path.home() / ".cache")) / "frankctl" / "numba"
    return str(base / h.hexdigest()[:16])


_os.environ.setdefault("NUMBA_CACHE_DIR", _numba_cache_dir())


def _point_numba_at_the_cache() -> None:
    # numba reads NUMBA_CACHE_DIR once, when it is imported. A script or notebook that imported
    # numba before frankctl would otherwise use numba's default, __pycache__ beside each
    # source, keyed per file only: a function loaded from there can carry machine code of
    # callees that have changed since (measured: the planners' apex prediction from an older
    # build, twice as slow; it could as well be wrong). Functions are bound to a cache when
    # decorated, so setting it before any frankctl module compiles is enough.
    import sys

    config = sys.modules.get("numba.core.config")
    if config is not None:
        setattr(config, "CACHE_DIR", _os.environ["NUMBA_CACHE_DIR"])  # a module attribute numba reads


_point_numba_at_the_cache()
