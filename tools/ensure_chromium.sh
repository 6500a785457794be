#!/usr/bin/env bash
# The report test opens the HTML in headless Chromium; install Debian's chromium when it is missing.
set -euo pipefail
if command -v chromium >/dev/null 2>&1 || command -v chromium-browser >/dev/null 2>&1; then exit 0; fi
if command -v apt-get >/dev/null 2>&1; then
  SUDO=""; [ "$(id -u)" -ne 0 ] && SUDO="sudo"
  echo "Installing Debian's chromium (for the report test)..."
  if $SUDO apt-get update -qq && DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y -qq chromium >/dev/null; then
    exit 0
  fi
  echo "Could not install chromium: the report test will be skipped." >&2
  exit 0
fi
echo "No chromium found and no apt-get: the report test will be skipped (install chromium to run it)." >&2
