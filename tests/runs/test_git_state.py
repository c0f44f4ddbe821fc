"""Run metadata records the commit of frankctl's own checkout, and says when it is not clean."""
import shutil
import subprocess

import pytest

from frankctl.runs.provenance import git_state

pytestmark = pytest.mark.skipif(shutil.which("git") is None, reason="git not installed")


def git(cwd, *args):
    return subprocess.run(["git", "-c", "user.name=t", "-c", "user.email=t@t", "-c", "init.defaultBranch=main",
                           *args], cwd=cwd, check=True, capture_output=True, text=True).stdout.strip()


def _project(root):
    (root / "frankctl").mkdir(parents=True)
    (root / "frankctl" / "__init__.py").write_text("")
    (root / ".gitignore").write_text("results/\n")
    git(root, "init", "-q")
    git(root, "add", ".")
    git(root, "commit", "-qm", "x")
    return root / "frankctl"


def test_clean_project_checkout(tmp_path):
    pkg = _project(tmp_path / "proj")
    assert git_state(pkg) == (git(pkg, "rev-parse", "HEAD"), False, False)


def test_untracked_and_modified_files_are_marked(tmp_path):
    pkg = _project(tmp_path / "proj")
    (pkg.parent / "results").mkdir()
    (pkg.parent / "results" / "run.csv").write_text("ignored output is not a change")
    assert git_state(pkg)[1:] == (False, False)
    (pkg / "new_module.py").write_text("x = 1\n")
    assert git_state(pkg)[1:] == (False, True)
    (pkg / "__init__.py").write_text("y = 2\n")
    assert git_state(pkg)[1:] == (True, True)


def test_package_inside_someone_elses_checkout_is_unknown(tmp_path):
    # e.g. installed (not editable) into a virtualenv that lives inside another repository
    outer = tmp_path / "other"
    outer.mkdir()
    (outer / "README").write_text("another project")
    git(outer, "init", "-q")
    git(outer, "add", ".")
    git(outer, "commit", "-qm", "x")
    pkg = outer / "venv" / "site-packages" / "frankctl"
    pkg.mkdir(parents=True)
    (pkg / "__init__.py").write_text("")
    assert git_state(pkg) == ("unknown", False, False)
    # ... even when that other repository tracks the copy
    git(outer, "add", ".")
    git(outer, "commit", "-qm", "vendored")
    assert git_state(pkg) == ("unknown", False, False)


def test_outside_any_checkout(tmp_path):
    pkg = tmp_path / "frankctl"
    pkg.mkdir()
    (pkg / "__init__.py").write_text("")
    assert git_state(pkg) == ("unknown", False, False)
