#!/usr/bin/env bash
# Set up everything on a fresh machine and run the whole pipeline on the built-in synthetic
# embryo. Outputs go to ./ntc_demo_output; napari opens when a display exists.
EXTRAS=all
source "$(dirname "$0")/_setup.sh"
exec "$VENV/bin/ntc" demo "$@"
