"""Connect to Ray: a local Ray started on demand, or a running cluster (``ray start --head``).

Ray is imported here only, so that commands which never scale out do not pay its import time.
Ray and Optuna come with the ``sweep`` extra; :func:`require_extra` turns a missing one into the
one-line bad-input error (exit 2) that names the install command, instead of a traceback.
"""

from __future__ import annotations

import importlib
import os
import signal
import sys
import threading
from types import ModuleType

from tornadodrone.errors import BadInputError, MissingExtraError, raise_interrupt
from tornadodrone.sweep.reaper import start_reaper

# Ray's object store defaults to 30 % of RAM; our trials pass folders, not big objects.
OBJECT_STORE_BYTES = 128 * 1024**2

# Ray starts its workers at niceness 15 (its `worker_niceness` setting), which keeps a driver responsive
# but starves the trials, our whole workload, whenever anything else runs: on two busy cores a 2-trial
# sweep that takes 20 s on an idle machine took 343 s, 18 s of it on the CPU. A local Ray started here sets
# it to 0, so trials compete as the command itself would; RAY_worker_niceness in the environment overrides.
WORKER_NICENESS_ENV = "RAY_worker_niceness"

SWEEP_INSTALL = "pip install 'tornadodrone[sweep]'"  # the extra that brings Ray Tune and Optuna


def require_extra(module: str, needed_by: str) -> ModuleType:
    """Import ``module`` (``ray``, ``ray.tune``, ``optuna``) of the ``sweep`` extra and return it.

    Raises:
        MissingExtraError: it, or a package it needs, is not installed; the message names what
            needs it, what is missing and :data:`SWEEP_INSTALL`.
    """
    try:
        return importlib.import_module(module)
    except ImportError as exc:
        missing = (exc.name or module).split(".")[0]
        raise MissingExtraError(
            f"{needed_by} needs the sweep extra ({missing} is not installed): {SWEEP_INSTALL}"
        ) from None


def connect(address: str | None = None, num_cpus: int | None = None, needed_by: str = "tornado sweep"):
    """Initialise Ray once per process and return the module.

    Args:
        address: ``None`` starts a local Ray with ``num_cpus`` CPUs; ``auto`` joins the cluster
            this machine belongs to; ``ray://HOST:10001`` joins a remote cluster's client server.
            ``RAY_ADDRESS`` in the environment is honoured when ``address`` is ``None``. A local
            Ray's workers inherit this process's environment (``PYTHONPATH`` included); a
            cluster's nodes need ``tornadodrone`` installed.
        num_cpus: CPUs of a local Ray (its scheduling slots, not a hard limit).
        needed_by: what asks for Ray, named in the error when it is not installed.

    Raises:
        MissingExtraError: Ray is not installed.
        BadInputError: the address cannot be reached.
    """
    ray = require_extra("ray", needed_by)
    if ray.is_initialized():
        return ray
    address = address or os.environ.get("RAY_ADDRESS") or None
    kwargs = {"include_dashboard": False, "log_to_driver": True, "configure_logging": False}
    try:
        if address is None:
            start_reaper()  # the local Ray ends with this process, even on SIGKILL
            os.environ.setdefault(WORKER_NICENESS_ENV, "0")  # read by the raylet this starts
            ray.init(num_cpus=num_cpus, object_store_memory=OBJECT_STORE_BYTES, **kwargs)
            _end_on_sigterm()
        else:
            ray.init(address=address, **kwargs)
    except (ConnectionError, ValueError, RuntimeError) as exc:
        raise BadInputError(f"--address {address}: cannot connect to Ray ({str(exc).splitlines()[0]})") from None
    return ray


def _end_on_sigterm() -> None:
    """SIGTERM ends the command as Ctrl-C does (its ``finally`` blocks stop Ray), in one line, exit 130.

    ``ray.init`` installs a handler of its own that prints a native stack trace and kills the process.
    """
    if threading.current_thread() is threading.main_thread():
        signal.signal(signal.SIGTERM, raise_interrupt)


def shutdown() -> None:
    """Stop the local Ray (or leave the cluster) if this process started it.

    Ray is not imported for this: a process that never imported it never started it (and one
    without the sweep extra has nothing to stop).
    """
    ray = sys.modules.get("ray")
    if ray is not None and ray.is_initialized():
        ray.shutdown()
