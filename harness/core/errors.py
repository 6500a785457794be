"""The failures proxbench reports in one line (``error: <what>: <why>``) instead of a traceback.

``UsageError``: the input is wrong (exit 2). ``MachineError``: the machine is (exit 3):
permissions, disk space, a missing library.
"""

from __future__ import annotations


class UsageError(ValueError):
    """Bad input: a wrong option, a path that is not what it should be, a refused overwrite."""


class MachineError(RuntimeError):
    """The machine cannot do what was asked: no space, no permission, no working LLVM."""
