"""One training process per run directory at a time.

Two trainings writing one directory interleave metrics.jsonl and the last writer's checkpoints
win, so `train` holds an exclusive lock on DIR/.lock while it runs. The lock is the kernel's
(`fcntl.flock`), not the file's existence: it ends with the process however the process ends,
so a lock left by a killed run is simply free, and taking it over needs no guess about whether
its holder is alive. The file's text names the holder for the message a second process prints.
"""

from __future__ import annotations

import fcntl
import json
import os
import socket
import time
from contextlib import contextmanager
from pathlib import Path

LOCK_NAME = ".lock"


class RunLocked(RuntimeError):
    """Another process holds the run directory; the message names it."""


@contextmanager
def run_lock(run_dir: Path):
    """Hold DIR/.lock exclusively for the body; RunLocked at once if another process holds it."""
    run_dir = Path(run_dir)
    run_dir.mkdir(parents=True, exist_ok=True)
    fd = os.open(run_dir / LOCK_NAME, os.O_RDWR | os.O_CREAT, 0o644)
    try:
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            raise RunLocked(f"{run_dir} is in use by {_holder(fd)}; wait for that run to end (or stop it), or use another directory") from None
        os.ftruncate(fd, 0)
        os.pwrite(fd, json.dumps({"pid": os.getpid(), "host": socket.gethostname(), "since": time.strftime("%Y-%m-%d %H:%M:%S")}).encode(), 0)
        yield
    finally:
        os.close(fd)  # releases the lock


def _holder(fd: int) -> str:
    try:
        info = json.loads(os.pread(fd, 4096, 0).decode() or "{}")
        return f"PID {info['pid']} on {info['host']} (since {info['since']})"
    except (ValueError, KeyError):
        return "another process (it has not written its name yet)"
