"""One command of the command line: what it checks before anything heavy, and what it runs."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass


@dataclass(frozen=True)
class Command:
    check: Callable
    """check(args) -> the device the command runs on;
    raises ConfigError for bad input, before anything is built or written."""
    run: Callable
    """run(args) -> the JSON-able result main() prints, or an int exit status (a relaunch)."""
