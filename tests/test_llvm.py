from pathlib import Path

import pytest

from renderers.mitsuba.llvm import LLVMNotFoundError, find_llvm, llvm_major


def _fake(tmp_path: Path, *names: str) -> tuple[str, ...]:
    for n in names:
        (tmp_path / n).write_bytes(b"")
    return (str(tmp_path / "libLLVM*.so*"),)


def test_version_parsing():
    assert llvm_major("/usr/lib/x86_64-linux-gnu/libLLVM-19.so") == 19
    assert llvm_major("/usr/lib64/libLLVM.so.18.1") == 18
    assert llvm_major("/usr/lib/llvm-17/lib/libLLVM.so") == 17
    assert llvm_major("/x/libfoo.so") is None


def test_picks_newest_usable(tmp_path):
    globs = _fake(tmp_path, "libLLVM-15.so", "libLLVM-19.so", "libLLVM-17.so")
    assert find_llvm(env={}, globs=globs).endswith("libLLVM-19.so")


def test_only_llvm15_says_what_to_install(tmp_path):
    globs = _fake(tmp_path, "libLLVM-15.so")
    with pytest.raises(LLVMNotFoundError) as e:
        find_llvm(env={}, globs=globs)
    msg = str(e.value)
    assert "LLVM 15" in msg and "apt-get install libllvm19" in msg and "scalar_rgb" in msg


def test_environment_variable_is_honoured(tmp_path):
    globs = _fake(tmp_path, "libLLVM-19.so", "libLLVM-18.so")
    forced = str(tmp_path / "libLLVM-18.so")
    assert find_llvm(env={"DRJIT_LIBLLVM_PATH": forced}, globs=globs) == forced
    with pytest.raises(LLVMNotFoundError, match="does not exist"):
        find_llvm(env={"DRJIT_LIBLLVM_PATH": str(tmp_path / "nope.so")}, globs=globs)
    _fake(tmp_path, "libLLVM-15.so")
    with pytest.raises(LLVMNotFoundError, match="is LLVM 15"):
        find_llvm(env={"DRJIT_LIBLLVM_PATH": str(tmp_path / "libLLVM-15.so")}, globs=globs)
