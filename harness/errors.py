"""One error path for the command line: an exception becomes ``(exit code, lines)``.

Exit 2: bad input (a spec, an option, a path, a damaged or foreign file). Exit 3: the machine
(permissions, disk space, memory, LLVM). Exit 130: interrupted. Anything else is a bug in
proxbench: one line that says so, exit 70; ``--debug`` shows the traceback.
"""

from __future__ import annotations

import errno

from harness.core.errors import MachineError, UsageError
from harness.core.fileio import DamagedFileError, YamlError

EXIT_BAD_INPUT = 2
EXIT_ENVIRONMENT = 3
EXIT_INTERNAL = 70
EXIT_INTERRUPTED = 130
_MACHINE_ERRNOS = {errno.ENOSPC, errno.EROFS, errno.EDQUOT, errno.EACCES, errno.EPERM, errno.EMFILE, errno.ENOMEM}


def _one_line(e: BaseException) -> str:
    return " ".join(str(e).split()) or type(e).__name__


def classify(e: BaseException) -> tuple[int, list[str]]:
    """The exit code and the ``error:`` lines (without the prefix) for an exception."""
    from scenarios.library import SpecError

    if isinstance(e, KeyboardInterrupt):
        return EXIT_INTERRUPTED, ["interrupted"]
    if isinstance(e, SpecError):
        return EXIT_BAD_INPUT, e.problems
    if isinstance(e, DamagedFileError):
        return EXIT_BAD_INPUT, [f"damaged file: {e.path}: {e.why} (`proxbench verify` checks a folder)"]
    if isinstance(e, UsageError | YamlError):
        return EXIT_BAD_INPUT, [_one_line(e)]
    if isinstance(e, MachineError):
        return EXIT_ENVIRONMENT, str(e).splitlines()
    if _is_llvm(e):
        return EXIT_ENVIRONMENT, str(e).splitlines()
    if isinstance(e, MemoryError):
        return EXIT_ENVIRONMENT, ["out of memory (a smaller resolution, fewer frames or fewer spp?)"]
    if isinstance(e, OSError):
        where = f"{e.filename}: " if e.filename else ""
        why = e.strerror or _one_line(e)
        if isinstance(e, PermissionError) or e.errno in _MACHINE_ERRNOS:
            return EXIT_ENVIRONMENT, [f"{where}{why}"]
        return EXIT_BAD_INPUT, [f"{where}{why}" if e.strerror else _one_line(e)]
    if _is_duckdb(e):
        return EXIT_BAD_INPUT, [f"query: {_one_line(e)}"]
    return EXIT_INTERNAL, [
        f"internal error ({type(e).__name__}: {_one_line(e)[:300]}); this is a bug in proxbench, "
        "please report it with the output of the same command and --debug"
    ]


def _is_llvm(e: BaseException) -> bool:
    try:
        from renderers.mitsuba.llvm import LLVMNotFoundError
    except ImportError:
        return False
    return isinstance(e, LLVMNotFoundError)


def _is_duckdb(e: BaseException) -> bool:
    return type(e).__module__.startswith("duckdb") or type(e).__module__.startswith("_duckdb")
