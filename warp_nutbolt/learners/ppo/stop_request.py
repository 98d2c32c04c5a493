"""Ctrl-C ends a training after the iteration it is in, with a checkpoint, instead of mid-update.

The first SIGINT only sets a flag the loop reads between iterations; a second one, for a user
who will not wait, raises KeyboardInterrupt as usual. Outside the main thread (where Python
allows no signal handler) the default behaviour stays.
"""

from __future__ import annotations

import signal
import threading


class StopRequest:
    def __init__(self):
        self.requested = False
        self._previous = None

    def _handle(self, signum, frame):
        if self.requested:
            raise KeyboardInterrupt
        self.requested = True

    def __enter__(self) -> StopRequest:
        if threading.current_thread() is threading.main_thread():
            self._previous = signal.signal(signal.SIGINT, self._handle)
        return self

    def __exit__(self, *exc) -> None:
        if self._previous is not None:
            signal.signal(signal.SIGINT, self._previous)
            self._previous = None
