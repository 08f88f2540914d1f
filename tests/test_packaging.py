"""The extension package: its manifest, the zip Blender's builder makes, installing it.

Building and validating use the tools inside the installed bpy wheel (tools/build_extension.py);
installing runs in a separate Python with its own Blender user folder, like a user would.
"""

import importlib.util
import json
import os
import re
import subprocess
import sys
import tomllib
import urllib.parse
import zipfile
from pathlib import Path

import pytest

pytestmark = pytest.mark.blender

ROOT = Path(__file__).resolve().parent.parent
MANIFEST = ROOT / "blender_manifest.toml"
BUILD_SCRIPT = ROOT / "tools" / "build_extension.py"
ADDON_MODULE = "bl_ext.user_default.pca_blend"
PANEL_CLASS = "PCABLEND_PT_main"  # the panel pca_blend.blender registers
BLOCKED_MODULES = ("bpy", "mathutils", "bpy_extras")
SUBPROCESS_TIMEOUT = 120  # seconds; each subprocess takes one or two

needs_bpy = pytest.mark.skipif(importlib.util.find_spec("bpy") is None, reason="bpy is not installed")


def load_manifest() -> dict:
    with MANIFEST.open("rb") as file:
        return tomllib.load(file)


def load_build_tool():
    """tools/build_extension.py as a module (tools/ is not a package)."""
    spec = importlib.util.spec_from_file_location("build_extension", BUILD_SCRIPT)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def checkout_modules(folder: str) -> set[str]:
    """The .py files of pca_blend/<folder> and its sub-packages, as archive names."""
    return {path.relative_to(ROOT).as_posix() for path in (ROOT / "pca_blend" / folder).rglob("*.py")
            if "__pycache__" not in path.parts}


@pytest.fixture(scope="module")
def built_zip(tmp_path_factory) -> Path:
    """The extension zip, built by the documented command into a fresh folder."""
    if importlib.util.find_spec("bpy") is None:
        pytest.skip("bpy is not installed")
    output_dir = tmp_path_factory.mktemp("dist")
    result = subprocess.run(
        [sys.executable, str(BUILD_SCRIPT), "--output-dir", str(output_dir)],
        capture_output=True, text=True, timeout=SUBPROCESS_TIMEOUT,
    )
    assert result.returncode == 0, result.stderr
    archive = Path(result.stdout.strip().splitlines()[-1])
    assert archive.parent == output_dir and archive.is_file()
    return archive


@pytest.fixture(scope="module")
def zip_names(built_zip) -> set[str]:
    with zipfile.ZipFile(built_zip) as archive:
        return set(archive.namelist())


# --- the manifest -----------------------------------------------------------------------


def test_manifest_names_the_pca_blend_add_on():
    manifest = load_manifest()
    assert manifest["schema_version"] == "1.0.0"
    assert manifest["id"] == "pca_blend"
    assert manifest["name"] == "PCA Blend"
    assert manifest["type"] == "add-on"


def test_manifest_gives_a_maintainer_contact_and_a_website():
    manifest = load_manifest()
    # Blender's own form, "Maintainer Name <username@addr.com>": a name and an address to write to.
    assert re.fullmatch(r"[^<>@]*\S <[^<>@\s]+@[^<>@\s]+\.[a-z]{2,}>", manifest["maintainer"]), manifest["maintainer"]
    website = urllib.parse.urlsplit(manifest["website"])
    assert website.scheme == "https" and "." in website.netloc and website.path.strip("/"), manifest["website"]


def test_manifest_version_matches_pyproject():
    with (ROOT / "pyproject.toml").open("rb") as file:
        pyproject = tomllib.load(file)
    assert load_manifest()["version"] == pyproject["project"]["version"]


def test_manifest_supports_blender_4_2_and_later():
    manifest = load_manifest()
    assert manifest["blender_version_min"] == "4.2.0"
    assert "blender_version_max" not in manifest


def test_manifest_license_is_the_gpl3_of_the_license_file():
    assert load_manifest()["license"] == ["SPDX:GPL-3.0-or-later"]
    license_text = (ROOT / "LICENSE").read_text(encoding="utf-8")
    assert license_text.split()[:6] == ["GNU", "GENERAL", "PUBLIC", "LICENSE", "Version", "3,"]
    assert "END OF TERMS AND CONDITIONS" in license_text  # the full text, not a stub


def test_manifest_tagline_is_short_and_unpunctuated():
    tagline = load_manifest()["tagline"]
    assert 0 < len(tagline) <= 64
    assert tagline[-1].isalnum()


def test_manifest_asks_for_file_access_only():
    assert set(load_manifest()["permissions"]) == {"files"}


def test_manifest_tags_animation():
    assert "Animation" in load_manifest()["tags"]


# --- the zip ----------------------------------------------------------------------------


def test_zip_holds_manifest_entry_point_and_license(zip_names):
    assert {"blender_manifest.toml", "__init__.py", "LICENSE"} <= zip_names


def test_zip_holds_every_core_module(zip_names):
    modules = checkout_modules("core")
    assert {"pca_blend/core/__init__.py", "pca_blend/core/io/bvh.py"} <= modules  # sub-packages too
    assert modules <= zip_names


def test_zip_holds_every_blender_module(zip_names):
    modules = checkout_modules("blender")
    assert "pca_blend/blender/__init__.py" in modules
    assert modules <= zip_names


@pytest.mark.parametrize("folder", ["tests", "bench", ".ci", "tools", "requirements", "sample_bvh", "out", "dist",
                                    "docs"])
def test_zip_leaves_out_development_folder(zip_names, folder):
    assert not [name for name in zip_names if name.startswith(folder + "/")]


def test_zip_leaves_out_dot_files_and_caches(zip_names):
    parts = {part for name in zip_names for part in name.split("/")}
    assert not [part for part in parts if part.startswith(".")]
    assert "__pycache__" not in parts
    assert not [name for name in zip_names if re.search(r"\.(pyc|zip|blend\d*)$", name)]


def test_zip_leaves_out_project_files(zip_names):
    assert "pyproject.toml" not in zip_names
    assert not [name for name in zip_names if name.endswith(".md")]


# --- Blender's validator ----------------------------------------------------------------


@needs_bpy
def test_validator_accepts_the_checkout():
    load_build_tool().validate(ROOT)


def test_validator_accepts_the_zip(built_zip):
    load_build_tool().validate(built_zip)


@needs_bpy
def test_validator_checks_the_website(tmp_path):
    (tmp_path / "__init__.py").write_text((ROOT / "__init__.py").read_text())
    website = load_manifest()["website"]
    manifest = MANIFEST.read_text().replace(f'website = "{website}"', f'website = " {website}"')
    assert f'website = " {website}"' in manifest
    (tmp_path / "blender_manifest.toml").write_text(manifest)
    build_tool = load_build_tool()
    with pytest.raises(build_tool.BuildError, match="website"):
        build_tool.validate(tmp_path)


@needs_bpy
def test_validator_rejects_a_tagline_ending_in_a_period(tmp_path):
    # Shows that the validator really runs on our manifest (and enforces what we rely on).
    (tmp_path / "__init__.py").write_text((ROOT / "__init__.py").read_text())
    manifest = MANIFEST.read_text().replace(
        f'tagline = "{load_manifest()["tagline"]}"', 'tagline = "Blend two clips."'
    )
    assert 'tagline = "Blend two clips."' in manifest
    (tmp_path / "blender_manifest.toml").write_text(manifest)
    build_tool = load_build_tool()
    with pytest.raises(build_tool.BuildError, match="tagline"):
        build_tool.validate(tmp_path)


# --- installing into Blender ------------------------------------------------------------

# Runs in a fresh Python: installs and enables the zip, looks at what got registered,
# disables it, looks again; prints one JSON line (with the error, if the install failed).
INSTALL_SCRIPT = """
import json, sys
import bpy

archive, module, panel = sys.argv[1:4]
addons = bpy.context.preferences.addons
state = {}
try:
    bpy.ops.extensions.package_install_files(filepath=archive, repo="user_default", enable_on_install=True)
except RuntimeError as error:  # what the operator raises when register() fails
    state["install_error"] = str(error)
state["enabled"] = module in addons
state["panel"] = hasattr(bpy.types, panel)
if state["enabled"]:
    bpy.ops.preferences.addon_disable(module=module)
state["enabled_after_disable"] = module in addons
state["panel_after_disable"] = hasattr(bpy.types, panel)
print("PCA_BLEND_STATE " + json.dumps(state), flush=True)
"""


@pytest.fixture(scope="module")
def install_state(built_zip, tmp_path_factory) -> dict:
    """What Blender shows after installing the zip, and after disabling the add-on."""
    user_resources = tmp_path_factory.mktemp("blender_user")
    env = {**os.environ, "BLENDER_USER_RESOURCES": str(user_resources)}
    # -I and a cwd outside the checkout: the add-on must work from the installed copy alone
    # (as bl_ext.user_default.pca_blend), not from a `pca_blend` found on sys.path.
    result = subprocess.run(
        [sys.executable, "-I", "-c", INSTALL_SCRIPT, str(built_zip), ADDON_MODULE, PANEL_CLASS],
        capture_output=True, text=True, env=env, cwd=user_resources, timeout=SUBPROCESS_TIMEOUT,
    )
    lines = [line for line in result.stdout.splitlines() if line.startswith("PCA_BLEND_STATE ")]
    assert lines, f"the install script stopped early (exit {result.returncode}):\n{result.stdout}\n{result.stderr}"
    state = json.loads(lines[-1].removeprefix("PCA_BLEND_STATE "))
    state["returncode"] = result.returncode
    state["output"] = result.stdout + result.stderr
    return state


def test_installing_the_zip_enables_the_add_on(install_state):
    assert "install_error" not in install_state, install_state["output"]
    assert install_state["enabled"], install_state["output"]


def test_enabled_add_on_registers_the_panel(install_state):
    assert install_state["panel"], install_state["output"]


def test_disabling_the_add_on_unregisters_it_cleanly(install_state):
    assert install_state["enabled"], install_state["output"]
    assert not install_state["enabled_after_disable"]
    assert not install_state["panel_after_disable"], install_state["output"]
    assert "Traceback" not in install_state["output"], install_state["output"]


def test_python_exits_cleanly_after_the_add_on_was_disabled(install_state):
    # bpy 4.2's module crashes at exit (-11) once a PointerProperty with a poll function has
    # been registered, even after unregistering it; 4.5's hangs there while it is registered.
    assert install_state["returncode"] == 0, install_state["output"]


# --- the core without Blender -----------------------------------------------------------

# Runs in a fresh Python where bpy, mathutils and bpy_extras cannot be imported; imports
# pca_blend, pca_blend.core and every module below it; prints their names as JSON.
NO_BPY_SCRIPT = """
import importlib, importlib.abc, json, pkgutil, sys

checkout, *blocked = sys.argv[1:]

class Blocker(importlib.abc.MetaPathFinder):
    def find_spec(self, name, path=None, target=None):
        if name.partition(".")[0] in blocked:
            raise ImportError(f"{name} is blocked for this test")
        return None

sys.meta_path.insert(0, Blocker())
sys.path.insert(0, checkout)
try:
    import bpy
except ImportError:
    pass
else:
    sys.exit("the blocker let bpy through")

import pca_blend, pca_blend.core
names = [info.name for info in pkgutil.walk_packages(pca_blend.core.__path__, "pca_blend.core.")]
for name in names:
    importlib.import_module(name)
print(json.dumps(names))
"""


def test_core_imports_without_bpy(tmp_path):
    result = subprocess.run(
        [sys.executable, "-I", "-c", NO_BPY_SCRIPT, str(ROOT), *BLOCKED_MODULES],
        capture_output=True, text=True, cwd=tmp_path, timeout=SUBPROCESS_TIMEOUT,
    )
    assert result.returncode == 0, result.stderr
    imported = set(json.loads(result.stdout.splitlines()[-1]))
    expected = {
        ".".join(Path(name).with_suffix("").parts).removesuffix(".__init__")
        for name in checkout_modules("core")
    } - {"pca_blend.core"}
    assert "pca_blend.core.io.bvh" in expected and expected <= imported
