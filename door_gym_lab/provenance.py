"""Which code made a result: the checkout's git commit, marked when tracked files were modified."""

from __future__ import annotations

import os
import subprocess
from pathlib import Path

#: The checkout this package is in (git runs there, whatever the caller's working directory).
REPO_ROOT = Path(__file__).resolve().parent.parent


def _git(*args: str) -> str:
    # GIT_DIR / GIT_WORK_TREE of the caller's shell would point git at another repository
    env = {k: v for k, v in os.environ.items() if k not in ("GIT_DIR", "GIT_WORK_TREE")}
    return subprocess.run(["git", *args], capture_output=True, text=True, check=True, timeout=5,
                          cwd=REPO_ROOT, env=env).stdout.strip()


def code_version() -> str:
    """The short git commit of the checkout, with ``+dirty`` when tracked files differ from it
    (untracked files, such as results being written, do not count; ``+status-unknown`` when git
    cannot tell); "unknown" outside a git checkout or without git. Never raises: a report is not
    lost over its provenance."""
    try:
        head = _git("rev-parse", "--short", "HEAD")
    except Exception:  # noqa: BLE001 - no git, not a checkout, anything
        return "unknown"
    try:
        return head + ("+dirty" if _git("status", "--porcelain", "--untracked-files=no") else "")
    except Exception:  # noqa: BLE001
        return head + "+status-unknown"
