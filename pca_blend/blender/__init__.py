"""The Blender layer: settings, operators and the sidebar panel over the numpy core."""

from __future__ import annotations

import bpy

from . import live, operators, panel, properties

classes = (*properties.classes, *operators.classes, *panel.classes)


def register() -> None:
    for cls in classes:
        bpy.utils.register_class(cls)
    properties.register()
    live.register()


def unregister() -> None:
    live.unregister()
    properties.unregister()
    for cls in reversed(classes):
        bpy.utils.unregister_class(cls)
