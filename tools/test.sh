#!/usr/bin/env bash
# Run the tests in the pinned environment (created on first use).
#
#   bash tools/test.sh [pytest arguments...]        e.g. bash tools/test.sh -m blender -x
#
# BPY picks the bpy wheel: 5.3 (the default, newest, Python 3.13) in .venv, or 5.0, 4.5, 4.2
# (Python 3.11) in .venv-5.0, .venv-4.5, .venv-4.2; VENV overrides the folder, e.g.
#   BPY=4.2 bash tools/test.sh -m blender
# The real clips in ../shared/mocap are used when that folder exists and
# PCA_BLEND_MOCAP_DIR is not set; without either, the tests that need them skip.
set -euo pipefail

cd "$(dirname "${BASH_SOURCE[0]}")/.."

bpy_version="${BPY:-5.3}"
# Another bpy gets a venv of its own, so .venv keeps the newest (each wheel is 370-420 MB).
if [[ "$bpy_version" == "5.3" ]]; then default_venv=".venv"; else default_venv=".venv-$bpy_version"; fi
venv="${VENV:-$default_venv}"
bash tools/setup_env.sh "$venv" "$bpy_version"

if [[ -z "${PCA_BLEND_MOCAP_DIR:-}" && -d ../shared/mocap ]]; then
    PCA_BLEND_MOCAP_DIR="$(cd ../shared/mocap && pwd)"
    export PCA_BLEND_MOCAP_DIR
fi

exec "$venv/bin/python" -m pytest "$@"
