#!/usr/bin/env bash
# Create (or bring up to date) a Python 3.11 virtual environment with the pinned bpy, numpy
# and pytest from requirements/bpy-<BPY_VERSION>.txt.
#
#   bash tools/setup_env.sh [VENV_DIR] [BPY_VERSION]      # defaults: .venv 5.0
#
# VENV_DIR is relative to the checkout. BPY_VERSION is major.minor: 5.0, 4.5 or 4.2.
# Running it again is cheap: the install is skipped while the stamp file in the venv
# matches the requirements file's hash. pip's own cache keeps reinstalls fast, so the
# wheels are never stored in the repository.
set -euo pipefail

cd "$(dirname "${BASH_SOURCE[0]}")/.."

venv="${1:-.venv}"
bpy_version="${2:-5.0}"
requirements="requirements/bpy-${bpy_version}.txt"
stamp="${venv}/.pca_blend-requirements.sha256"

if [[ ! -f "$requirements" ]]; then
    echo "setup_env: no $requirements; bpy versions with pins:" \
        "$(cd requirements && ls bpy-*.txt | sed 's/^bpy-//; s/\.txt$//' | tr '\n' ' ')" >&2
    exit 2
fi

# bpy wheels exist for one Python version only (3.11 for Blender 4.2 to 5.0).
find_python() {
    if command -v python3.11 >/dev/null 2>&1; then
        echo python3.11
    elif command -v python3 >/dev/null 2>&1 \
        && [[ "$(python3 -c 'import sys; print(sys.version_info[:2] == (3, 11))')" == True ]]; then
        echo python3
    else
        echo "setup_env: Python 3.11 is needed (neither python3.11 nor a python3 of 3.11 found)" >&2
        return 1
    fi
}

# A venv whose interpreter no longer runs (its base Python moved) is rebuilt from scratch.
if [[ -d "$venv" ]] && ! "$venv/bin/python" -c '' >/dev/null 2>&1; then
    echo "setup_env: $venv is broken, recreating it"
    rm -rf "$venv"
fi

if [[ ! -x "$venv/bin/python" ]]; then
    python="$(find_python)"
    echo "setup_env: creating $venv with $python"
    "$python" -m venv "$venv"
fi

wanted="$(sha256sum "$requirements" | cut -d' ' -f1)"
if [[ -f "$stamp" && "$(cat "$stamp")" == "$wanted" ]]; then
    echo "setup_env: $venv is up to date with $requirements"
    exit 0
fi

echo "setup_env: installing $requirements into $venv"
rm -f "$stamp"  # an interrupted install must not look finished
"$venv/bin/python" -m pip install --disable-pip-version-check -r "$requirements"
echo "$wanted" >"$stamp"
echo "setup_env: $venv is ready with $requirements"
