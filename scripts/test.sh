#!/usr/bin/env bash
# Set up everything on a fresh machine and run the test suite (extra arguments go to pytest).
# GUI tests run under Xvfb through pytest-xvfb; real-data tests read ../shared/data.
EXTRAS=${EXTRAS:-testing}
source "$(dirname "$0")/_setup.sh"
exec "$VENV/bin/python" -m pytest "$@"
