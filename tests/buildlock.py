"""One `make` at a time in the checkout's build/ across pytest-xdist workers.

Several test files drive make targets that write the same folders (build/qemu-plugin is built by
the firmware replay and by both plugin tests; build/check-c by the static and sanitizer checks).
Make's own dependency tracking does not protect against two processes writing one target, so
tests that run such a target in the checkout hold this lock (an flock, released if the worker dies).
"""
from __future__ import annotations

import contextlib
import fcntl
import subprocess
from pathlib import Path
from typing import Iterator

from vsa2gen.paths import repo_root

ROOT = repo_root()


@contextlib.contextmanager
def held() -> Iterator[None]:
    """Hold the checkout's build lock for the duration of the block."""
    lock = Path(ROOT) / "build" / ".tests-make.lock"
    lock.parent.mkdir(parents=True, exist_ok=True)
    with open(lock, "w") as fh:
        fcntl.flock(fh, fcntl.LOCK_EX)
        try:
            yield
        finally:
            fcntl.flock(fh, fcntl.LOCK_UN)


def make(*args: str, **kwargs) -> subprocess.CompletedProcess:
    """`make ARGS` in the checkout under the lock; keyword arguments go to subprocess.run."""
    with held():
        return subprocess.run(["make", *args], cwd=ROOT, **kwargs)
