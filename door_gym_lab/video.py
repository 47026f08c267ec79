"""Videos of evaluation episodes (the "video" extra): the file names, the size option, and the
recording wrapper (gymnasium's ``RecordVideo``, one episode per file)."""

from __future__ import annotations

import argparse
import os
import re
import shutil
import uuid
import warnings
from pathlib import Path

VIDEO_INSTALL_HINT = 'pip install -e ".[video]"'


def require_moviepy() -> None:
    """Raise ImportError with the install hint unless moviepy (for gymnasium's RecordVideo) imports."""
    try:
        import moviepy  # noqa: F401
    except ImportError as err:
        raise ImportError(f"--video needs moviepy (the 'video' extra): {VIDEO_INSTALL_HINT}") from err


def video_name(label: str, family: str) -> str:
    """File name of the video of a (policy label, family) cell: ``<label>_<family>.mp4``."""
    return re.sub(r"[^A-Za-z0-9._-]+", "_", f"{label}_{family}") + ".mp4"


def parse_video_size(text: str) -> tuple[int, int]:
    """``"WxH"`` -> (W, H); both even (H.264 in yuv420p, which every player reads, needs even sizes)."""
    m = re.fullmatch(r"\s*(\d+)\s*[xX]\s*(\d+)\s*", str(text))
    if not m:
        raise argparse.ArgumentTypeError(f"expected WIDTHxHEIGHT, e.g. 480x360, got {text!r}")
    w, h = int(m.group(1)), int(m.group(2))
    if w < 16 or h < 16 or w % 2 or h % 2:
        raise argparse.ArgumentTypeError(f"video width and height must be even and >= 16, got {w}x{h}")
    return w, h


def record_video(env, path: str | Path):
    """``env`` (render_mode="rgb_array") wrapped in gymnasium's ``RecordVideo``, recording its first
    episode to ``path``. The clip is written into a fresh folder beside ``path`` and moved onto it
    when the episode's recording stops (at ``close()``). A rendering or encoding failure warns and
    drops the video; it never changes or ends the episode."""
    from gymnasium.wrappers import RecordVideo

    target = Path(path)
    target.parent.mkdir(parents=True, exist_ok=True)
    folder = target.parent / f".{target.stem}-{uuid.uuid4().hex[:8]}.tmp"  # absent: RecordVideo creates it

    class _OneVideo(RecordVideo):
        def _drop(self, err: BaseException) -> None:
            warnings.warn(f"video {target} not recorded: {type(err).__name__}: {err}", RuntimeWarning, stacklevel=3)
            self.recorded_frames = []
            self.recording = False

        def _capture_frame(self):
            try:
                super()._capture_frame()
            except Exception as err:  # noqa: BLE001 - a video problem is not an episode failure
                self._drop(err)

        def stop_recording(self):
            try:
                super().stop_recording()
                clips = sorted(folder.glob("*.mp4"))
                if clips:
                    os.replace(clips[0], target)
            except Exception as err:  # noqa: BLE001
                self._drop(err)

        def close(self):
            try:
                super().close()
            finally:
                shutil.rmtree(folder, ignore_errors=True)

    return _OneVideo(env, str(folder), episode_trigger=lambda ep: ep == 0, name_prefix="episode",
                     disable_logger=True)

