#!/usr/bin/env bash
# Blend the two bundled walks with the batch command and list what it wrote to out/.
#
#   bash tools/demo.sh
#
# BPY (default 5.3, in .venv) and VENV pick the environment, as for tools/test.sh.
set -euo pipefail

cd "$(dirname "${BASH_SOURCE[0]}")/.."

bpy_version="${BPY:-5.3}"
if [[ "$bpy_version" == "5.3" ]]; then default_venv=".venv"; else default_venv=".venv-$bpy_version"; fi
venv="${VENV:-$default_venv}"
bash tools/setup_env.sh "$venv" "$bpy_version"

# Importing bpy writes Blender's user config; keep the user's own one untouched.
if [[ -z "${BLENDER_USER_RESOURCES:-}" ]]; then
    BLENDER_USER_RESOURCES="$(mktemp -d)"
    export BLENDER_USER_RESOURCES
    trap 'rm -rf "$BLENDER_USER_RESOURCES"' EXIT
fi

mkdir -p out
"$venv/bin/python" -m pca_blend sample_bvh/walk_a.bvh sample_bvh/walk_b.bvh \
    -o out/walk_a+walk_b.bvh \
    --report out/report.json \
    --save-blend out/walk_a+walk_b.blend \
    --preview out/preview.svg \
    --force
ls -l out/
