"""Validate and build the PCA Blend extension zip with Blender's own tools.

Usage, from any folder, with the Python that has bpy installed:

    python tools/build_extension.py [--output-dir dist]

Runs `blender_ext.py validate` (it ships in the bpy wheel) on the checkout, then `build`
into the output folder (default: `dist/` in the checkout), then `validate` on the zip, and
prints the zip's path. bpy is only located, never imported: importing it is slow and
writes Blender's config. This script does not import pca_blend either, so it works
whatever state the code is in.
"""

import argparse
import importlib.util
import subprocess
import sys
import tomllib
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
MANIFEST = ROOT / "blender_manifest.toml"


class BuildError(Exception):
    """The extension could not be validated or built; the message says why."""


def bpy_scripts_dir() -> Path:
    """The `scripts` folder of the installed bpy wheel (`<site-packages>/bpy/<ver>/scripts`)."""
    spec = importlib.util.find_spec("bpy")  # finds the package without importing it
    if spec is None or not spec.submodule_search_locations:
        raise BuildError(f"bpy is not installed for {sys.executable}; run tools/setup_env.sh")
    package_dir = Path(next(iter(spec.submodule_search_locations)))
    # The wheel keeps Blender's data in a folder named for the version, e.g. bpy/5.0/.
    candidates = sorted(package_dir.glob("[0-9]*.[0-9]*/scripts"))
    if len(candidates) != 1:
        raise BuildError(f"expected one <version>/scripts folder in {package_dir}, found {candidates}")
    return candidates[0]


def blender_ext_script() -> Path:
    """Path of Blender's extension command line tool, `blender_ext.py`."""
    script = bpy_scripts_dir() / "addons_core" / "bl_pkg" / "cli" / "blender_ext.py"
    if not script.is_file():
        raise BuildError(f"Blender's extension tool is missing: {script}")
    return script


def valid_tags_file() -> Path:
    """Blender's list of valid extension tags, for `--valid-tags`."""
    tags = bpy_scripts_dir() / "modules" / "_bpy_internal" / "extensions" / "tags.py"
    if not tags.is_file():
        raise BuildError(f"Blender's tag list is missing: {tags}")
    return tags


def run_blender_ext(*args: str) -> None:
    """Run `blender_ext.py` with `args`; raise BuildError with its output when it fails."""
    command = [sys.executable, str(blender_ext_script()), *args]
    result = subprocess.run(command, capture_output=True, text=True)
    if result.returncode != 0:
        raise BuildError(
            f"blender_ext {args[0]} failed (exit {result.returncode}):\n{result.stdout}{result.stderr}"
        )


def validate(path: Path) -> None:
    """Check a source folder or a built zip against Blender's manifest rules and tag list."""
    run_blender_ext("validate", str(path), f"--valid-tags={valid_tags_file()}")


def zip_name() -> str:
    """The file name Blender's builder gives the zip: `<id>-<version>.zip`."""
    with MANIFEST.open("rb") as file:
        manifest = tomllib.load(file)
    return f"{manifest['id']}-{manifest['version']}.zip"


def build(output_dir: Path) -> Path:
    """Validate the checkout, build the zip into `output_dir`, validate the zip; return its path."""
    validate(ROOT)
    output_dir.mkdir(parents=True, exist_ok=True)  # the builder wants an existing folder
    archive = output_dir / zip_name()
    run_blender_ext(
        "build",
        "--source-dir", str(ROOT),
        "--output-dir", str(output_dir),
        f"--valid-tags={valid_tags_file()}",
    )
    if not archive.is_file():
        raise BuildError(f"the builder reported success but {archive} does not exist")
    validate(archive)
    return archive


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument(
        "--output-dir",
        type=Path,
        default=ROOT / "dist",
        help="folder for the zip (created if missing; default: dist/ in the checkout)",
    )
    args = parser.parse_args(argv)
    try:
        archive = build(args.output_dir.resolve())
    except BuildError as error:
        print(f"build_extension: {error}", file=sys.stderr)
        return 1
    print(archive)
    return 0


if __name__ == "__main__":
    sys.exit(main())
