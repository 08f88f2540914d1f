#!/usr/bin/env bash
# Run the tests in the pinned environment (created on first use).
#
#   bash tools/test.sh [pytest arguments...]        e.g. bash tools/test.sh -m blender -x
#
# VENV (default .venv) and BPY (default 5.0) pick the environment, e.g.
#   VENV=.venv-4.2 BPY=4.2 bash tools/test.sh -m blender
# The real clips in ../shared/mocap are used when that folder exists and
# PCA_BLEND_MOCAP_DIR is not set; without either, the tests that need them skip.
set -euo pipefail

cd "$(dirname "${BASH_SOURCE[0]}")/.."

bpy_version="${BPY:-5.0}"
# Another bpy gets a venv of its own, so .venv keeps 5.0 (each wheel is about 370 MB).
if [[ "$bpy_version" == "5.0" ]]; then default_venv=".venv"; else default_venv=".venv-$bpy_version"; fi
venv="${VENV:-$default_venv}"
bash tools/setup_env.sh "$venv" "$bpy_version"

if [[ -z "${PCA_BLEND_MOCAP_DIR:-}" && -d ../shared/mocap ]]; then
    PCA_BLEND_MOCAP_DIR="$(cd ../shared/mocap && pwd)"
    export PCA_BLEND_MOCAP_DIR
fi

exec "$venv/bin/python" -m pytest "$@"
