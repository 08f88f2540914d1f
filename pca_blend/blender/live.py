"""Live: re-bake the result in place whenever a setting of the blend changes.

Blender's message bus tells of property changes made in the UI. Property update callbacks
would be the obvious way, but under the bpy 4.2 module any Python function attached to a
PropertyGroup crashes Python at exit (see properties.py). Subscriptions are dropped when a
file loads, so a load handler makes them again.

A slider dragged with Live on changes its property many times a second; the notification
only marks the result dirty and starts a timer (unless one is waiting), and the timer
re-bakes once with the values as they are then: the last value wins, nothing queues up.
The re-bake reuses what did not change (`live_cache`) and overwrites the keys in place.
"""

from __future__ import annotations

import bpy
from bpy.app.handlers import persistent

from ..core.errors import PcaBlendError
from ..core.io.messages import quote
from . import properties

# The settings whose change re-bakes a live result.
LIVE_PROPERTIES = (
    "n_components", "sigma_target", "pick_n_by_sigma", "recipe", "custom_recipe", "base", "frame_count",
    "align", "dtw_band", "align_facing", "space", "up", "foot_lock", "use_smooth", "smooth_hz", "use_clamp", "clamp_deg",
)

_OWNER = object()  # identifies this module's message bus subscriptions


def rebake_if_live(context=None) -> bool:
    """Re-bake the current result in place if Live is on; True if it did.

    Errors do not raise (there is no operator to report them): they are kept in the
    settings' `live_status`, which the panel shows.
    """
    from . import workflow

    context = context or bpy.context
    scene = getattr(context, "scene", None)
    settings = getattr(scene, "pca_blend", None)
    if settings is None or not settings.live:
        return False
    if settings.source_a is None or settings.source_b is None:
        settings.live_status = "Live: pick A and B"
        return False
    try:
        baked = workflow.bake_scene(context, in_place=True)
    except PcaBlendError as error:
        settings.live_status = f"Live: {str(error).splitlines()[0]}"
        return False
    except Exception as error:  # a bug of ours: shown, not raised into Blender's event loop
        settings.live_status = f"Live failed unexpectedly ({type(error).__name__}: {error})"
        return False
    settings.live_status = f"Live: {quote(baked.action.name)} (σ = {baked.result.sigma:.4f})"
    return True


REBAKE_DELAY = 0.02  # seconds: changes within it (a slider's drag) make one re-bake
_pending = False  # a change waits for the timer


def notify(*_args) -> None:
    """What the message bus calls on a change: keep one n (σ's pick, at most K), and with Live
    on mark the result dirty and start the re-bake's timer, once."""
    global _pending
    settings = getattr(getattr(bpy.context, "scene", None), "pca_blend", None)
    if settings is None:
        return
    properties.sync_n(settings)
    if not settings.live:
        return
    _pending = True
    if not bpy.app.timers.is_registered(run_pending):
        bpy.app.timers.register(run_pending, first_interval=REBAKE_DELAY)


def run_pending() -> None:
    """The timer: one re-bake for every change since the last (returns None: runs once)."""
    global _pending
    if _pending:
        _pending = False
        rebake_if_live()
    return None


def is_pending() -> bool:
    return _pending


def subscribe() -> None:
    from .properties import PCABLEND_PG_settings

    bpy.msgbus.clear_by_owner(_OWNER)
    for name in LIVE_PROPERTIES:
        bpy.msgbus.subscribe_rna(key=(PCABLEND_PG_settings, name), owner=_OWNER, args=(), notify=notify)


@persistent
def _subscribe_after_load(_dummy) -> None:
    from . import live_cache

    live_cache.clear()  # another file's sources: nothing kept is of use (and memory comes back)
    subscribe()


def register() -> None:
    subscribe()
    bpy.app.handlers.load_post.append(_subscribe_after_load)


def unregister() -> None:
    # A handler left behind would also crash the bpy 4.2 module at exit.
    if _subscribe_after_load in bpy.app.handlers.load_post:
        bpy.app.handlers.load_post.remove(_subscribe_after_load)
    bpy.msgbus.clear_by_owner(_OWNER)
    if bpy.app.timers.is_registered(run_pending):
        bpy.app.timers.unregister(run_pending)
    from . import live_cache

    live_cache.clear()
