"""Find a working LLVM for Dr.Jit's LLVM backend and load Mitsuba with it.

Dr.Jit 1.5 emits ``llvm.minimum``/``llvm.maximum``, which LLVM 15's x86 backend cannot compile:
the process aborts inside code generation ("Cannot select ... fminimum"). So we require LLVM >= 16
and choose the library before drjit is first imported. ``DRJIT_LIBLLVM_PATH`` is honoured when set.
"""

from __future__ import annotations

import glob
import os
import re
import sys
from pathlib import Path

MIN_LLVM_MAJOR = 16
SEARCH_GLOBS = (
    "/usr/lib/*-linux-gnu/libLLVM-*.so*",
    "/usr/lib/*-linux-gnu/libLLVM.so.*",
    "/usr/lib/llvm-*/lib/libLLVM-*.so*",
    "/usr/lib/llvm-*/lib/libLLVM.so*",
    "/usr/lib64/libLLVM-*.so*",
    "/usr/lib64/libLLVM.so.*",
    "/usr/local/lib/libLLVM*.so*",
    "/opt/homebrew/opt/llvm/lib/libLLVM.dylib",
    "/usr/local/opt/llvm/lib/libLLVM.dylib",
)
INSTALL_HINT = (
    "Mitsuba's llvm_ad_rgb variant needs LLVM >= {min} (LLVM 15 aborts in code generation).\n"
    "  Debian/Ubuntu: sudo apt-get install libllvm19\n"
    "  Fedora:        sudo dnf install llvm-libs\n"
    "  macOS:         brew install llvm\n"
    "or point DRJIT_LIBLLVM_PATH at a libLLVM of version >= {min}, or run with\n"
    "--backend scalar_rgb to use the slow scalar fallback."
)


class LLVMNotFoundError(RuntimeError):
    pass


def llvm_major(path: str) -> int | None:
    """Major version from a library name such as libLLVM-19.so, libLLVM.so.18.1 or llvm-17/."""
    name = os.path.basename(path)
    for pat in (r"libLLVM-(\d+)", r"libLLVM\.so\.(\d+)", r"libLLVM\.(\d+)\.dylib"):
        m = re.search(pat, name)
        if m:
            return int(m.group(1))
    m = re.search(r"llvm-(\d+)", path)
    return int(m.group(1)) if m else None


def candidates(globs: tuple[str, ...] = SEARCH_GLOBS) -> list[tuple[int, str]]:
    """(major, path) of LLVM libraries found on this machine, newest first."""
    found: dict[str, int] = {}
    for g in globs:
        for p in glob.glob(g):
            major = llvm_major(p)
            if major is not None and os.path.isfile(p):
                real = os.path.realpath(p)
                found.setdefault(real, major)
    return sorted(((m, p) for p, m in found.items()), reverse=True)


def find_llvm(env: dict[str, str] | None = None, globs: tuple[str, ...] = SEARCH_GLOBS) -> str:
    """Path of a usable libLLVM (>= 16): DRJIT_LIBLLVM_PATH if set, else the newest found."""
    env = os.environ if env is None else env
    forced = env.get("DRJIT_LIBLLVM_PATH")
    if forced:
        if not Path(forced).is_file():
            raise LLVMNotFoundError(
                f"DRJIT_LIBLLVM_PATH={forced} does not exist.\n" + INSTALL_HINT.format(min=MIN_LLVM_MAJOR)
            )
        major = llvm_major(forced)
        if major is not None and major < MIN_LLVM_MAJOR:
            raise LLVMNotFoundError(
                f"DRJIT_LIBLLVM_PATH={forced} is LLVM {major}.\n" + INSTALL_HINT.format(min=MIN_LLVM_MAJOR)
            )
        return forced
    usable = [(m, p) for m, p in candidates(globs) if m >= MIN_LLVM_MAJOR]
    if not usable:
        seen = ", ".join(f"{p} (LLVM {m})" for m, p in candidates(globs)) or "none"
        raise LLVMNotFoundError(
            f"No LLVM >= {MIN_LLVM_MAJOR} found (seen: {seen}).\n" + INSTALL_HINT.format(min=MIN_LLVM_MAJOR)
        )
    return usable[0][1]


def load_mitsuba(variant: str = "llvm_ad_rgb", threads: int | None = None):
    """Import mitsuba with ``variant`` set; for LLVM variants choose the LLVM library first.

    Returns the ``mitsuba`` module. Raises LLVMNotFoundError with install advice when an LLVM
    variant is asked for and no usable LLVM exists (no silent fallback to scalar_rgb).
    """
    if variant.startswith("llvm") and "drjit" not in sys.modules:
        os.environ["DRJIT_LIBLLVM_PATH"] = find_llvm()
    import drjit as dr
    import mitsuba as mi

    if variant not in mi.variants():
        from harness.core.errors import UsageError

        raise UsageError(f"variant: unknown Mitsuba variant '{variant}' (known: {', '.join(mi.variants())})")
    mi.set_variant(variant)
    if threads is not None:
        dr.set_thread_count(threads)
    return mi
