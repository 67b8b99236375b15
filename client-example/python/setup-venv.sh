#!/bin/sh
# Creates (or updates) the Python virtual environment for dujd's Python client and tests:
# iceoryx2 0.10.0 (the bindings matching the Rust crate), pytest, rosbags 0.11.9 (an independent
# rosbag2 writer, for the soak from a bag), mcap 1.6.0 (the format's reference reader, Foxglove's:
# it reads a recording from its summary, as tools do), Cyclone DDS 11.0.1 (the
# independent ROS 2 peer of dujd-ros2's end-to-end tests, tests/ros2/; its wheel carries its own
# C library) and PyYAML 6.0.3 (what `ros2 topic pub` parses its values with: the README's lines
# are checked with it, tests/python/test_readme_ros2.py). Idempotent: an existing venv is reused and pip only installs what is missing.
#
#   client-example/python/setup-venv.sh            # -> <repo>/.venv
#   client-example/python/setup-venv.sh /opt/venv  # -> /opt/venv
#
# Then: <venv>/bin/python -m pytest tests/python -q   (from the repository root)
set -eu

repo=$(cd "$(dirname "$0")/../.." && pwd)
venv=${1:-"$repo/.venv"}
python=${PYTHON:-python3}

if [ ! -x "$venv/bin/python" ]; then
    "$python" -m venv "$venv"
fi
# iceoryx2 must match the Rust side's version: the shared-memory layout of the services
# differs between releases.
# rosbags: an independent rosbag2 writer (its own CDR and MCAP code), for the soak test that
# plays a bag dujd did not write (tests/tests/recording.rs).
"$venv/bin/python" -m pip install --disable-pip-version-check -q "iceoryx2==0.10.0" pytest "cyclonedds==11.0.1" "rosbags==0.11.9" "mcap==1.6.0" "PyYAML==6.0.3"
"$venv/bin/python" -c 'import iceoryx2, pytest, cyclonedds.domain, rosbags.rosbag2, mcap.reader, yaml; print("venv ready:", __import__("sys").prefix, "pytest", pytest.__version__)'
