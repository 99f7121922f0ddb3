#!/usr/bin/env bash
# Gradescope autograder image setup: run once when the autograder is built (as root, in
# $SOURCE_DIR, default /autograder/source, where Gradescope unpacks the autograder's zip: this
# repository with tools/gradescope/setup.sh and run_autograder).
#
# Installs what `make env` needs (CPython 3.11 with venv, cmake, a C/C++ compiler) and builds the
# package's own environment: ROS 2 from PyPI wheels, the message packages, tf2_ros, xsarm_twist.
set -euo pipefail
SOURCE_DIR="${SOURCE_DIR:-/autograder/source}"
cd "$SOURCE_DIR"
if ! command -v python3.11 >/dev/null || ! command -v cmake >/dev/null || ! command -v c++ >/dev/null; then
    export DEBIAN_FRONTEND=noninteractive
    apt-get update
    apt-get install -y --no-install-recommends python3.11 python3.11-venv python3.11-dev cmake make g++ gcc
fi
make env
