"""TornadoDrone: land a Crazyflie on a moving, windy platform.

Importing the package registers the gymnasium environment ``TornadoLanding-v0`` (single env
and a vector entry point); nothing heavy (numba, torch) is imported here.
"""

import os
import tempfile
from importlib import metadata
from pathlib import Path

try:
    __version__ = metadata.version("tornadodrone")
except metadata.PackageNotFoundError:  # a source tree on sys.path without an install
    __version__ = "0+unknown"


def _register_gymnasium() -> None:
    import gymnasium

    if "TornadoLanding-v0" not in gymnasium.registry:
        gymnasium.register(
            id="TornadoLanding-v0",
            entry_point="tornadodrone.gym_envs:make_env",
            vector_entry_point="tornadodrone.gym_envs:make_vector_env",
        )


def _writable(path: Path) -> bool:
    return os.access(path, os.W_OK)


def numba_cache_dir(package_dir: Path, home: Path, temp: Path, writable=_writable) -> Path | None:
    """Where numba should cache the compiled kernels, or None for its own choice.

    numba caches beside the sources (``__pycache__``), else under the user's home; when neither
    is writable (a read-only install and a read-only HOME) every compile fails. Then the cache
    goes to a per-user folder under the temporary directory instead.
    """
    if writable(package_dir) or writable(home):
        return None
    return temp / f"tornadodrone-numba-{os.getuid() if hasattr(os, 'getuid') else 'user'}"


def _set_numba_cache() -> None:
    if "NUMBA_CACHE_DIR" in os.environ:  # the user's choice
        return
    where = numba_cache_dir(Path(__file__).resolve().parent, Path.home(), Path(tempfile.gettempdir()))
    if where is not None:
        os.environ["NUMBA_CACHE_DIR"] = str(where)  # read by numba at its import, which comes later


_set_numba_cache()
_register_gymnasium()

__all__ = ["__version__"]
