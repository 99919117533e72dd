#!/usr/bin/env bash
# Check (and, as root on Debian, install) what the set-up needs from the system:
# Python 3.11 with venv and headers, a C/C++ compiler, cmake and make.
# The ROS 2 wheels are cp311 builds, so the interpreter must be Python 3.11.
set -euo pipefail
PYTHON=${1:-python3}

missing=()
if ! command -v "$PYTHON" >/dev/null 2>&1; then
  missing+=(python3 python3-venv python3-dev)
else
  version=$("$PYTHON" -c 'import sys; print("%d.%d" % sys.version_info[:2])')
  if [ "$version" != "3.11" ]; then
    echo "error: $PYTHON is Python $version; the ROS 2 Jazzy wheels need Python 3.11." >&2
    echo "       Run with PYTHON=/path/to/python3.11 (e.g. make test PYTHON=python3.11)." >&2
    exit 1
  fi
  "$PYTHON" -c 'import ensurepip, venv' >/dev/null 2>&1 || missing+=(python3-venv)
  include=$("$PYTHON" -c 'import sysconfig; print(sysconfig.get_paths()["include"])')
  [ -f "$include/Python.h" ] || missing+=(python3-dev)
fi
command -v cmake >/dev/null 2>&1 || missing+=(cmake)
command -v g++ >/dev/null 2>&1 || missing+=(g++)
command -v gcc >/dev/null 2>&1 || missing+=(gcc)

[ ${#missing[@]} -eq 0 ] && exit 0

if [ "$(id -u)" = "0" ] && command -v apt-get >/dev/null 2>&1; then
  echo "installing system packages: ${missing[*]}"
  apt-get update -qq
  DEBIAN_FRONTEND=noninteractive apt-get install -y -qq "${missing[@]}" >/dev/null
else
  echo "error: missing system packages: ${missing[*]}" >&2
  echo "       Install them with: sudo apt-get install ${missing[*]}" >&2
  exit 1
fi
