"""A result's code version: the checkout's commit, marked +dirty when tracked files were changed,
whatever directory the caller runs in."""

import shutil
import subprocess

import pytest

from door_gym_lab import provenance
from door_gym_lab.provenance import REPO_ROOT, code_version

pytestmark = pytest.mark.skipif(shutil.which("git") is None or not (REPO_ROOT / ".git").exists(),
                                reason="needs git and a git checkout")


def _git(*args):
    return subprocess.run(["git", *args], cwd=REPO_ROOT, capture_output=True, text=True, check=True).stdout.strip()


def test_code_version_is_the_checkouts_commit_and_says_whether_tracked_files_changed(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)  # not the checkout: git must still look at the package's own
    version = code_version()
    assert version.split("+")[0] == _git("rev-parse", "--short", "HEAD")
    assert version.endswith("+dirty") == bool(_git("status", "--porcelain", "--untracked-files=no"))


def test_code_version_is_unknown_outside_a_checkout(tmp_path, monkeypatch):
    monkeypatch.setattr(provenance, "REPO_ROOT", tmp_path)
    monkeypatch.setenv("GIT_CEILING_DIRECTORIES", str(tmp_path.parent))  # no repository above it either
    assert code_version() == "unknown"


def test_code_version_ignores_a_git_dir_of_the_callers_environment(tmp_path, monkeypatch):
    head = _git("rev-parse", "--short", "HEAD")
    other = tmp_path / "other"
    subprocess.run(["git", "init", "-q", str(other)], check=True)
    monkeypatch.setenv("GIT_DIR", str(other / ".git"))
    assert code_version().split("+")[0] == head
