#!/usr/bin/env bash
# Make sure an LLVM >= 16 shared library exists for Dr.Jit; install Debian's libllvm19 if not.
set -euo pipefail
if [ -n "${DRJIT_LIBLLVM_PATH:-}" ] && [ -f "$DRJIT_LIBLLVM_PATH" ]; then exit 0; fi
shopt -s nullglob
for v in 21 20 19 18 17 16; do
  found=(/usr/lib/*-linux-gnu/libLLVM-$v.so* /usr/lib/llvm-$v/lib/libLLVM*.so*)
  if [ ${#found[@]} -gt 0 ]; then exit 0; fi
done
if command -v apt-get >/dev/null 2>&1; then
  SUDO=""; [ "$(id -u)" -ne 0 ] && SUDO="sudo"
  echo "Installing Debian's libllvm19 (Mitsuba's LLVM backend needs LLVM >= 16)..."
  $SUDO apt-get update -qq && DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y -qq libllvm19 >/dev/null
  exit 0
fi
echo "No LLVM >= 16 found. Install one (Debian/Ubuntu: apt-get install libllvm19; Fedora: dnf install llvm-libs;" >&2
echo "macOS: brew install llvm) or set DRJIT_LIBLLVM_PATH to a libLLVM of version >= 16." >&2
exit 1
