"""Where a run came from, as metadata.json records it: frankctl's own commit and whether the
checkout was clean, and the versions of the libraries the numbers depend on."""
from __future__ import annotations

import platform
import subprocess
from pathlib import Path

import frankctl


def git_state(src: Path | None = None) -> tuple[str, bool, bool]:
    """(commit, dirty, untracked) of frankctl's own source checkout; ('unknown', False, False)
    when the package is not in one.

    The checkout must be the project itself (its top level holds this package, tracked): an
    installed copy that happens to sit inside some other repository, or a run started from
    inside another checkout, must not record that repository's commit as frankctl's.
    ``dirty`` is a change to a tracked file of the project; ``untracked`` an unignored file git
    does not know (a new module or config a run may have used).
    """
    pkg = (src or Path(frankctl.__file__)).resolve()
    pkg = pkg if pkg.is_dir() else pkg.parent

    def git(*args: str) -> subprocess.CompletedProcess:
        return subprocess.run(["git", "-C", str(pkg), *args], capture_output=True, text=True, timeout=5)

    try:
        top = git("rev-parse", "--show-toplevel").stdout.strip()
        if not top or Path(top).resolve() != pkg.parent:
            return "unknown", False, False
        if git("ls-files", "--error-unmatch", "--", "__init__.py").returncode != 0:
            return "unknown", False, False
        commit = git("rev-parse", "HEAD").stdout.strip() or "unknown"
        status = git("-C", top, "status", "--porcelain", "--untracked-files=all").stdout.splitlines()
        dirty = any(not line.startswith("??") for line in status)
        untracked = any(line.startswith("??") for line in status)
        return commit, dirty, untracked
    except (OSError, subprocess.SubprocessError):
        return "unknown", False, False


def versions() -> dict[str, str]:
    out = {"python": platform.python_version()}
    for mod in ("numpy", "scipy", "numba", "pydantic"):
        try:
            out[mod] = __import__(mod).__version__
        except Exception:  # pragma: no cover - version lookup must never stop a run
            out[mod] = "unknown"
    return out
