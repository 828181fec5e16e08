"""Where TornadoDrone keeps files that belong to the user, not to a run: caches.

Nothing here depends on the current directory. The folder is platformdirs' user cache folder
(``$XDG_CACHE_HOME/tornadodrone`` or ``~/.cache/tornadodrone`` on Linux, ``~/Library/Caches`` on
macOS, ``%LOCALAPPDATA%`` on Windows).
"""

from __future__ import annotations

from pathlib import Path

import platformdirs


def user_cache_dir() -> Path:
    """The user's cache folder for TornadoDrone (created on first use)."""
    path = platformdirs.user_cache_path("tornadodrone", appauthor=False)
    path.mkdir(parents=True, exist_ok=True)
    return path


def cflib_cache_dir() -> Path | None:
    """cflib's read-write TOC cache (``Crazyflie(rw_cache=...)``): log and param TOCs keyed by their CRC.

    With a folder cflib stores each TOC once and stops warning "Could not save cache" on every
    connect; a reconnect to the same firmware (or emulator TOC) skips the TOC download. None when
    the folder cannot be made (a read-only home): cflib then downloads the TOCs on every connect.
    """
    try:
        path = user_cache_dir() / "cflib"
        path.mkdir(exist_ok=True)
    except OSError:
        return None
    return path
