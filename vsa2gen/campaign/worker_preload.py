"""Preload of the LocalCluster's worker processes (dask's `preload`): they ignore SIGINT.

A Ctrl-C on a terminal goes to the whole foreground process group, workers included; the campaign
process alone handles it (cancel the tasks, close the cluster), instead of every worker dying with
a KeyboardInterrupt traceback.
"""
from __future__ import annotations

import signal
import threading
from typing import Any


def dask_setup(worker: Any) -> None:
    """Called by dask in each worker process at its start: ignore SIGINT there."""
    if threading.current_thread() is threading.main_thread():  # signal handlers live in the main thread
        signal.signal(signal.SIGINT, signal.SIG_IGN)
