"""File locks of a campaign store: one per running point (``.running.lock``), one per sweep (``.sweep.lock``),
one over the writing of its tables (``.tables.lock``).

They are ``flock`` locks, so they die with the process that holds them: a killed run never looks as if it
were still running.
"""

from __future__ import annotations

import fcntl
import json
import os
import socket
import time
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import IO, Any

from jamrheo.campaign.spec import CampaignError

RUNNING_LOCK = ".running.lock"
SWEEP_LOCK = ".sweep.lock"
TABLES_LOCK = ".tables.lock"
#: How long a writer of the tables waits for another one (reading a summary per point takes milliseconds).
TABLES_LOCK_WAIT_SECONDS = 600.0


@contextmanager
def exclusive_lock(path: Path, payload: dict[str, Any], wait_seconds: float = 0.0) -> Iterator[bool]:
    """Try to take an exclusive flock on ``path`` for up to ``wait_seconds``; yield whether it was taken.

    The short wait lets a run start while ``status`` (or the sweep's progress bar) probes the lock.
    """
    path.parent.mkdir(parents=True, exist_ok=True)
    handle: IO[str] = open(path, "a+")
    try:
        deadline = time.monotonic() + wait_seconds
        while True:
            try:
                fcntl.flock(handle, fcntl.LOCK_EX | fcntl.LOCK_NB)
                break
            except BlockingIOError:
                if time.monotonic() >= deadline:
                    yield False
                    return
                time.sleep(0.05)
        handle.seek(0)
        handle.truncate()
        handle.write(json.dumps(payload))
        handle.flush()
        try:
            yield True
        finally:
            fcntl.flock(handle, fcntl.LOCK_UN)
    finally:
        handle.close()


def lock_is_held(path: Path) -> bool:
    """Whether a process holds ``path`` exclusively (a shared probe, released at once, writes nothing)."""
    if not path.exists():
        return False
    with open(path) as handle:
        try:
            fcntl.flock(handle, fcntl.LOCK_SH | fcntl.LOCK_NB)
        except BlockingIOError:
            return True
        fcntl.flock(handle, fcntl.LOCK_UN)
        return False


@contextmanager
def sweep_lock(root: Path) -> Iterator[None]:
    """Hold the campaign's sweep lock, or refuse with a clear message if another sweep holds it."""
    lock = root / SWEEP_LOCK
    with exclusive_lock(lock, {"pid": os.getpid(), "host": socket.gethostname(), "started": time.time()}) as taken:
        if not taken:
            raise CampaignError(f"another sweep is running on this campaign (it holds {lock}); wait for it to finish")
        yield
