"""The error a user can fix, and what is left: bugs.

Every error roughgen raises for the user's input, files or machine derives from :class:`RoughgenError`;
the command line prints it as one line and exits with its :attr:`~RoughgenError.exit_code` (2). Any other
exception that reaches the command line is a bug in roughgen: it prints one line saying so and where the
traceback was written, and exits with :data:`BUG_EXIT` (``EX_SOFTWARE``).
"""

from __future__ import annotations

#: The exit status of a bug (``EX_SOFTWARE`` of ``sysexits.h``).
BUG_EXIT = 70


class RoughgenError(Exception):
    """A problem the user can fix, said in one line: what is wrong, where, and what to do."""

    exit_code = 2

    def __str__(self) -> str:
        # a KeyError-like repr never reaches the user: the message as given
        return str(self.args[0]) if len(self.args) == 1 else super().__str__()


class UnknownNameError(RoughgenError, KeyError):
    """A name the user gave (a model, function, scenario, controller, link) that is not known; the message
    lists the known ones."""


class BadValueError(RoughgenError, ValueError):
    """A value the user gave (in a file, a flag or a call) that is out of its range; the message says
    which, where, and what it must be."""
