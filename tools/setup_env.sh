#!/usr/bin/env bash
# Create (or bring up to date) a virtual environment with the pinned bpy, numpy, scipy and
# pytest from requirements/bpy-<BPY_VERSION>.txt, on the Python that bpy wheel is built for.
#
#   bash tools/setup_env.sh [VENV_DIR] [BPY_VERSION]      # defaults: .venv 5.3
#
# VENV_DIR is relative to the checkout. BPY_VERSION is major.minor: 5.3 (Python 3.13), or
# 5.0, 4.5, 4.2 (Python 3.11). The interpreter is looked up as python3.X on PATH, then a
# python3 of that version, then pyenv's versions; PYTHON=/path/to/python3.X overrides.
# Running it again is cheap: the install is skipped while the stamp file in the venv
# matches the requirements file's hash. A venv on another Python than the one wanted (an
# old .venv of bpy 5.0 on 3.11, say) is rebuilt. pip's own cache keeps reinstalls fast, so
# the wheels are never stored in the repository.
set -euo pipefail

cd "$(dirname "${BASH_SOURCE[0]}")/.."

venv="${1:-.venv}"
bpy_version="${2:-5.3}"
requirements="requirements/bpy-${bpy_version}.txt"
stamp="${venv}/.pca_blend-requirements.sha256"

if [[ ! -f "$requirements" ]]; then
    echo "setup_env: no $requirements; bpy versions with pins:" \
        "$(cd requirements && ls bpy-*.txt | sed 's/^bpy-//; s/\.txt$//' | tr '\n' ' ')" >&2
    exit 2
fi

# Each bpy wheel is built for one Python version only: Blender 4.2 to 5.0 embed 3.11,
# Blender 5.1 and newer 3.13.
case "$bpy_version" in
    4.* | 5.0) python_version="3.11" ;;
    *) python_version="3.13" ;;
esac

# is_python VERSION COMMAND...: true when COMMAND runs and is Python VERSION. (A pyenv shim
# is on PATH even when its version is not selected; it then fails to run, so run it.)
is_python() {
    local version="$1"
    shift
    [[ "$("$@" -c 'import sys; print("%d.%d" % sys.version_info[:2])' 2>/dev/null)" == "$version" ]]
}

# The interpreter itself, not a shim in front of it that depends on the shell's settings.
real_executable() {
    "$1" -c 'import sys; print(sys.executable)'
}

# find_python VERSION: print the path of a Python VERSION interpreter, or explain and fail.
find_python() {
    local version="$1" candidate tried=()
    if [[ -n "${PYTHON:-}" ]]; then
        if is_python "$version" "$PYTHON"; then
            real_executable "$PYTHON"
            return 0
        fi
        echo "setup_env: PYTHON=$PYTHON is not a working Python $version (bpy $bpy_version needs $version)" >&2
        return 1
    fi
    for candidate in "python$version" python3; do
        if is_python "$version" "$candidate"; then
            real_executable "$candidate"
            return 0
        fi
        tried+=("$candidate on PATH")
    done
    # pyenv: its installed versions, newest patch release first.
    local pyenv_root="${PYENV_ROOT:-}"
    if [[ -z "$pyenv_root" ]] && command -v pyenv >/dev/null 2>&1; then
        pyenv_root="$(pyenv root 2>/dev/null || true)"
    fi
    [[ -n "$pyenv_root" ]] || pyenv_root="$HOME/.pyenv"
    if [[ -d "$pyenv_root/versions" ]]; then
        while IFS= read -r candidate; do
            if is_python "$version" "$candidate"; then
                real_executable "$candidate"
                return 0
            fi
        done < <(ls -d "$pyenv_root/versions/$version".*/bin/"python$version" 2>/dev/null | sort -V -r)
    fi
    tried+=("$pyenv_root/versions/$version.*")
    echo "setup_env: bpy $bpy_version needs Python $version, which was not found (tried:" \
        "$(IFS=,; echo "${tried[*]}" | sed 's/,/, /g')). Install Python $version" \
        "or point PYTHON at one." >&2
    return 1
}

venv_python_version() {
    "$venv/bin/python" -c 'import sys; print("%d.%d" % sys.version_info[:2])' 2>/dev/null
}

# A venv whose interpreter no longer runs (its base Python moved) or is another version
# than this bpy needs is rebuilt from scratch.
if [[ -d "$venv" ]]; then
    if ! "$venv/bin/python" -c '' >/dev/null 2>&1; then
        echo "setup_env: $venv is broken, recreating it"
        rm -rf "$venv"
    elif [[ "$(venv_python_version)" != "$python_version" ]]; then
        echo "setup_env: $venv has Python $(venv_python_version), bpy $bpy_version needs" \
            "$python_version; recreating it"
        rm -rf "$venv"
    fi
fi

if [[ ! -x "$venv/bin/python" ]]; then
    python="$(find_python "$python_version")"
    echo "setup_env: creating $venv with $python (Python $python_version)"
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
