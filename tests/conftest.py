"""Shared fixtures: where the samples and real clips are, and a fresh empty Blender."""

import importlib.util
import os
import sys
import tempfile
from pathlib import Path

import pytest

# Importing bpy writes into Blender's user folders: keep the user's own config untouched.
# This must happen before anything imports bpy.
_USER_RESOURCES = tempfile.mkdtemp(prefix="pca_blend_test_blender_")
os.environ.setdefault("BLENDER_USER_RESOURCES", _USER_RESOURCES)

ROOT = Path(__file__).resolve().parent.parent
SAMPLE_DIR = ROOT / "sample_bvh"


def sample_files() -> list[Path]:
    return sorted(SAMPLE_DIR.glob("*.bvh"))


def mocap_dir() -> Path | None:
    folder = os.environ.get("PCA_BLEND_MOCAP_DIR")
    return Path(folder) if folder and Path(folder).is_dir() else None


def mocap_files() -> list[Path]:
    folder = mocap_dir()
    return sorted(folder.glob("*.bvh")) if folder else []


def rigs_dir() -> Path | None:
    """Real rigged characters: $PCA_BLEND_RIGS_DIR, else the rigs folder beside the real clips."""
    folder = os.environ.get("PCA_BLEND_RIGS_DIR")
    if folder:
        return Path(folder) if Path(folder).is_dir() else None
    clips = mocap_dir()
    return clips.parent / "rigs" if clips and (clips.parent / "rigs").is_dir() else None


@pytest.fixture
def rigs() -> Path:
    folder = rigs_dir()
    if folder is None:
        pytest.skip("no folder of real rigs ($PCA_BLEND_RIGS_DIR, or rigs beside $PCA_BLEND_MOCAP_DIR)")
    return folder


@pytest.fixture
def samples() -> tuple[Path, Path]:
    """The two bundled walks, A then B."""
    return SAMPLE_DIR / "walk_a.bvh", SAMPLE_DIR / "walk_b.bvh"


@pytest.fixture
def mocap() -> Path:
    folder = mocap_dir()
    if folder is None:
        pytest.skip("PCA_BLEND_MOCAP_DIR is not set to a folder of real clips")
    return folder


@pytest.fixture(scope="session")
def bpy_module():
    """The bpy module (skips where it is not installed)."""
    return pytest.importorskip("bpy")


@pytest.fixture
def empty_blender(bpy_module):
    """A fresh empty Blender for every test (references from before it are invalid)."""
    bpy_module.ops.wm.read_factory_settings(use_empty=True)
    yield bpy_module
    bpy_module.ops.wm.read_factory_settings(use_empty=True)


@pytest.fixture(scope="module")
def addon(bpy_module):
    """pca_blend registered once per test module, as Blender registers an enabled add-on."""
    import pca_blend.blender as layer

    layer.register()
    yield layer
    layer.unregister()


@pytest.fixture
def scene(addon, empty_blender):
    """An empty scene with the add-on registered."""
    return empty_blender.context.scene


@pytest.fixture
def imported(scene, samples, bpy_module):
    """The samples imported as A and B through the panel's Import; the scene's settings."""
    path_a, path_b = samples
    assert bpy_module.ops.pca_blend.import_pair(filepath_a=str(path_a), filepath_b=str(path_b)) == {'FINISHED'}
    return scene.pca_blend


@pytest.fixture(scope="module")
def generator():
    """sample_bvh/make_samples.py as a module (it is a script, not part of the package)."""
    spec = importlib.util.spec_from_file_location("make_samples", SAMPLE_DIR / "make_samples.py")
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module  # dataclasses look their module up here
    try:
        spec.loader.exec_module(module)
        yield module
    finally:
        sys.modules.pop(spec.name, None)


_exit_status = 0


def pytest_sessionfinish(session, exitstatus):
    global _exit_status
    _exit_status = int(exitstatus)


@pytest.hookimpl(trylast=True)
def pytest_unconfigure(config):
    """Under the bpy 4.2 module, a glTF export made in this process leaves Python crashing at
    interpreter exit (signal 11, after every test has passed and the summary is printed; 4.5
    and newer exit cleanly). The batch command leaves the same way (`cli.main`): end the
    process with pytest's own exit status before that teardown."""
    bpy = sys.modules.get("bpy")
    if bpy is not None and tuple(bpy.app.version[:2]) < (4, 3):
        sys.stdout.flush()
        sys.stderr.flush()
        os._exit(_exit_status)
