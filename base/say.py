"""The one way roughgen tells the user something while it works: a line on standard error, at once."""

from __future__ import annotations

import sys


def say(msg: str) -> None:
    print(msg, file=sys.stderr, flush=True)
