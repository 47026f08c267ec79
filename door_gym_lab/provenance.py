"""Which code made a result: the checkout's git commit, marked when tracked files were modified."""

from __future__ import annotations

import subprocess
from pathlib import Path

#: The checkout this package is in (git runs there, whatever the caller's working directory).
REPO_ROOT = Path(__file__).resolve().parent.parent


def code_version() -> str:
    """The short git commit of the checkout, with ``+dirty`` when tracked files differ from it
    (untracked files, such as results being written, do not count); "unknown" outside a git
    checkout or without git."""
    try:
        def git(*args: str) -> str:
            return subprocess.run(["git", *args], capture_output=True, text=True, check=True, timeout=5,
                                  cwd=REPO_ROOT).stdout.strip()

        head = git("rev-parse", "--short", "HEAD")
        return head + ("+dirty" if git("status", "--porcelain", "--untracked-files=no") else "")
    except (OSError, subprocess.SubprocessError):
        return "unknown"
