"""Entry point of the PCA Blend extension; the code lives in the `pca_blend` subpackage.

Blender wants the extension's `__init__.py` beside `blender_manifest.toml`, so the top of
the checkout is the extension's package root: installed, Blender imports this file as
`bl_ext.user_default.pca_blend` and the code as its subpackage `.pca_blend`. Outside
Blender (tests, `python -m pca_blend`) the checkout is on `sys.path` and `pca_blend` is a
top-level package of its own, and this file is never imported.

The hand-over is a relative import done inside `register()`/`unregister()`: relative,
because the absolute name depends on the repository Blender installs into; lazy, so that
importing this file costs nothing and needs no bpy.
"""


def register() -> None:
    """Register the add-on's classes (called by Blender on enable)."""
    from .pca_blend import blender as _blender

    _blender.register()


def unregister() -> None:
    """Unregister the add-on's classes (called by Blender on disable)."""
    from .pca_blend import blender as _blender

    _blender.unregister()
