"""The batch preview: one plain SVG picture of a blend, written without any drawing library.

On top, σ(k) against k (the paper's Fig. 2) with the chosen n marked. Below, a strip of
stick figures seen from the side at evenly spaced frames of the base clip: A and B at the
frames paired with each base frame, and the result, overlaid in three colours (the paper's
Figs. 8 and 11).

The side view is heading-free: each pose is turned about the vertical through its root so
that its clip's direction of travel points right (+Z of the file to the right, Y up), and
its root's horizontal position is moved to the middle of its slot. So walks that turn, and
skeletons whose rest pose faces another way than +Z, still show from the side. All numbers
are written with fixed decimals: the same blend always gives the same bytes.
"""

from __future__ import annotations

import html
import math
import re
from dataclasses import dataclass

import numpy as np

from ..align.modes import sample_frames
from ..rotations.euler import axis_rotation
from ..method.blend import BlendResult
from ..motion.clip import Clip
from ..errors import PcaBlendError
from ..rotations.facing import heading_angles
from ..motion.kinematics import joint_transforms

COLOR_A = "#1f77b4"  # blue
COLOR_B = "#ff7f0e"  # orange
COLOR_RESULT = "#2ca02c"  # green, drawn last (on top)
COLOR_N = "#d62728"  # red: the chosen n on the σ curve

SIGMA_DRAW_UNTIL = 0.999  # the curve stops where σ reaches this (but never before n + 2)
FIGURES_PER_ROW = 8
MAX_FIGURES = 64
MAX_NAME_LENGTH = 60  # longer clip names are cut short in the picture

WIDTH = 1000
_MARGIN = 20.0
# The σ panel's plot area.
_PLOT_LEFT, _PLOT_RIGHT, _PLOT_TOP, _PLOT_BOTTOM = 80.0, 960.0, 62.0, 300.0
_LEGEND_Y = 362.0
_LEGEND_LINE = 20.0  # a legend too wide for one line goes on the next, this much lower
_CHARACTER_WIDTH = 7.5  # a generous average width of a 13 px sans-serif character
_STRIP_TITLE_Y = 390.0  # both moved down by the legend's extra lines
_STRIP_TOP = 400.0
_HEADROOM = 30.0  # pixels a pose may reach above the base clip's height before the figures shrink
_FIGURE_HEIGHT = 190.0  # pixels for the base clip's standing height
_BELOW_GROUND = 14.0  # pixels a foot may reach below the ground line before the figures shrink

# Characters XML 1.0 does not allow anywhere, not even escaped.
_NOT_XML = re.compile("[\x00-\x08\x0b\x0c\x0e-\x1f\ufffe\uffff]")


@dataclass(frozen=True)
class _Figure:
    """A clip's joints and End Sites in the file's axes, and what places it on the ground."""

    points: np.ndarray  # (F, P, 3) joints in skeleton order, then End Sites
    bones: tuple[tuple[int, int], ...]  # point index pairs joined by a line
    root: np.ndarray  # (F, 3) root position
    headings: np.ndarray  # (F,) root heading, radians (see facing.heading_angles)


# Points of a Z-up clip turned into Y-up axes (x, y, z) -> (x, z, -y): the picture's code
# then reads heights along Y and the ground in the XZ plane for either up axis.
_TO_Y_UP = {"y": np.eye(3), "z": np.array([[1.0, 0.0, 0.0], [0.0, 0.0, 1.0], [0.0, -1.0, 0.0]])}


def _figure(clip: Clip, root_name: str, up: str) -> _Figure:
    """The clip's joints and End Sites in Y-up axes, its motion root's path and heading."""
    positions, orientations = joint_transforms(clip)
    turn = _TO_Y_UP[up]
    positions = positions @ turn.T
    orientations = turn @ orientations
    joints = clip.skeleton.joints
    root = clip.skeleton.joint_index(root_name)
    ends = [i for i, joint in enumerate(joints) if joint.end_site is not None]
    end_points = [
        positions[:, i] + np.einsum("fij,j->fi", orientations[:, i], np.asarray(joints[i].end_site, dtype=float))
        for i in ends
    ]
    points = np.concatenate([positions, *(p[:, None] for p in end_points)], axis=1)
    bones = tuple((i, joint.parent) for i, joint in enumerate(joints) if joint.parent >= 0)
    bones += tuple((len(joints) + k, i) for k, i in enumerate(ends))
    return _Figure(points, bones, positions[:, root], heading_angles(orientations[:, root]))


def ground_height(points: np.ndarray) -> float:
    """Floor height of (F, P, 3) poses: the 5th percentile over frames of the lowest point
    (not the minimum, so that one bad frame does not lift the whole clip)."""
    return float(np.percentile(np.asarray(points)[:, :, 1].min(axis=1), 5))


def standing_height(points: np.ndarray) -> float:
    """Typical height of (F, P, 3) poses: the median over frames of lowest to highest point."""
    heights = np.asarray(points)[:, :, 1]
    return float(np.median(heights.max(axis=1) - heights.min(axis=1)))


def travel_direction(root_positions: np.ndarray, headings: np.ndarray) -> float:
    """Angle about +Y (from +Z) of a clip's mean horizontal root velocity, seen heading-free.

    Each frame's step is turned back by that frame's heading, so a walk that curves still
    has one direction. A clip that does not travel keeps its root's local +Z (angle 0).
    """
    root_positions = np.asarray(root_positions, dtype=float)
    steps = np.diff(root_positions, axis=0)
    if steps.shape[0] == 0:
        return 0.0
    steps[:, 1] = 0.0
    back = axis_rotation(-np.asarray(headings, dtype=float)[:-1], "Y")
    mean = np.einsum("fij,fj->i", back, steps) / steps.shape[0]
    if math.hypot(mean[0], mean[2]) <= 1e-9 * max(1.0, float(np.abs(root_positions).max())):
        return 0.0
    return math.atan2(mean[0], mean[2])


def side_view(points: np.ndarray, root: np.ndarray, headings: np.ndarray, forward: float,
              ground: float) -> np.ndarray:
    """(F, P, 2) poses from the side: (forward, up) relative to the root's ground point.

    Each frame is turned by ``-(heading + forward)`` about the vertical through its root, which
    takes the clip's direction of travel to +Z; then +Z is drawn to the right and Y up, the
    root's horizontal position at 0 and ``ground`` at height 0.
    """
    turn = axis_rotation(-(np.asarray(headings, dtype=float) + forward), "Y")
    centred = np.asarray(points, dtype=float) - np.asarray(root, dtype=float)[:, None] * np.array([1.0, 0.0, 1.0])
    turned = np.einsum("fij,fpj->fpi", turn, centred)
    return np.stack([turned[:, :, 2], turned[:, :, 1] - ground], axis=-1)


def preview_frames(frame_count: int, frame_time: float, every: float | None = None, figures: int = 8) -> np.ndarray:
    """Frames of the base clip to draw: ``figures`` evenly spaced from the first to the last
    (no more than the clip has), or, if ``every`` is given, one every ``every`` seconds."""
    if every is not None:
        try:
            step = float(every)
        except (TypeError, ValueError):
            raise PcaBlendError(f"preview: the interval must be a number of seconds, got {every!r}") from None
        if not (math.isfinite(step) and step > 0):
            raise PcaBlendError(f"preview: the interval must be a positive number of seconds, got {every!r}")
        last_time = (frame_count - 1) * frame_time
        count = int(math.floor(last_time / step + 1e-9)) + 1
        if count > MAX_FIGURES:
            raise PcaBlendError(
                f"preview: a figure every {step:g} s gives {count} figures over {last_time:g} s, "
                f"more than the {MAX_FIGURES} that fit: give a longer interval"
            )
        frames = np.rint(np.arange(count) * step / frame_time).astype(int)
        return np.unique(np.clip(frames, 0, frame_count - 1))
    if isinstance(figures, bool) or not isinstance(figures, (int, np.integer)) or not 1 <= figures <= MAX_FIGURES:
        raise PcaBlendError(f"preview: the number of figures must be a whole number 1..{MAX_FIGURES}, "
                            f"got {figures!r}")
    count = min(int(figures), frame_count)
    if count == 1:
        return np.zeros(1, dtype=int)
    return np.rint(np.linspace(0, frame_count - 1, count)).astype(int)


def sigma_range(sigma: np.ndarray, n_components: int) -> int:
    """The last k the curve shows: where σ first reaches 0.999, at least n + 2, at most K."""
    sigma = np.asarray(sigma, dtype=float)
    channel_count = sigma.size - 1
    reached = np.flatnonzero(sigma >= SIGMA_DRAW_UNTIL)
    last = int(reached[0]) if reached.size else channel_count
    return min(channel_count, max(last, n_components + 2))


def preview_svg(result: BlendResult, *, every: float | None = None, figures: int = 8) -> str:
    """The picture of a blend as SVG text: the σ(k) curve with n marked, and A, B and the
    result as stick figures from the side at ``figures`` evenly spaced frames of the base clip
    (or one every ``every`` seconds), A and B at the frames paired with each."""
    pair = result.pair
    base_clip = pair.base_clip
    other_clip = pair.clip_b if pair.base == "a" else pair.clip_a
    frames = preview_frames(base_clip.frame_count, base_clip.frame_time, every, figures)

    base = _figure(base_clip, pair.motion_root, pair.up)
    other = _figure(other_clip, pair.motion_root, pair.up)
    blended = _figure(result.clip, pair.motion_root, pair.up)
    base_forward = travel_direction(base.root, base.headings)
    base_ground = ground_height(base.points)
    base_poses = side_view(base.points, base.root, base.headings, base_forward, base_ground)[frames]
    other_poses = side_view(other.points, other.root, other.headings,
                            travel_direction(other.root, other.headings), ground_height(other.points))
    # The result has the base's root path and heading: drawn in the base's frame and on its
    # floor, so that feet which float or sink show as such.
    result_poses = side_view(blended.points, blended.root, base.headings, base_forward, base_ground)[frames]
    other_times = np.asarray(pair.pairing.other_times, dtype=float)[frames]
    other_poses = _at_frames(other_poses, other_times / other_clip.frame_time)

    pose_a, pose_b = (base_poses, other_poses) if pair.base == "a" else (other_poses, base_poses)
    bones_a, bones_b = (base.bones, other.bones) if pair.base == "a" else (other.bones, base.bones)
    legend, legend_lines = _legend(result)
    below_legend = (legend_lines - 1) * _LEGEND_LINE
    layout = _layout(_STRIP_TOP + below_legend, standing_height(base.points), [pose_a, pose_b, result_poses],
                     len(frames))
    rows = -(-len(frames) // FIGURES_PER_ROW)
    height = int(math.ceil(layout.strip_top + rows * layout.row_height + _MARGIN))
    out = [
        '<?xml version="1.0" encoding="UTF-8"?>',
        f'<svg xmlns="http://www.w3.org/2000/svg" width="{WIDTH}" height="{height}" '
        f'viewBox="0 0 {WIDTH} {height}" font-family="sans-serif" font-size="13">',
        f'<rect width="{WIDTH}" height="{height}" fill="#ffffff"/>',
        f'<text x="{_num(_MARGIN)}" y="26.00" font-size="16" font-weight="bold">'
        f'pca_blend: {_text(result.name)}</text>',
    ]
    out += _sigma_panel(np.asarray(result.analysis.sigma, dtype=float), result.n_components)
    out += legend
    other_label = _other_label(pair.base)
    out.append(f'<text x="{_num(_MARGIN)}" y="{_num(_STRIP_TITLE_Y + below_legend)}">Side view at '
               f"{len(frames)} frames of the base clip {pair.base.upper()}, {other_label} at the paired "
               "times; each root fixed in its slot</text>")
    out += _strip(frames, base_clip.frame_time, other_times, other_label,
                  [(pose_a, bones_a, "a", COLOR_A, "1.8"), (pose_b, bones_b, "b", COLOR_B, "1.8"),
                   (result_poses, blended.bones, "result", COLOR_RESULT, "2.4")], layout)
    out.append("</svg>")
    return "\n".join(out) + "\n"


def _other_label(base: str) -> str:
    """The letter of the clip that is not the base."""
    return "A" if base == "b" else "B"


def _at_frames(poses: np.ndarray, positions: np.ndarray) -> np.ndarray:
    """(F, P, 2) poses at fractional frame positions, linearly."""
    # A looping clip's paired time may fall between its last frame and its first: go on round.
    looped = np.concatenate([poses, poses[:1]], axis=0)
    flat = looped.reshape(looped.shape[0], -1)
    return sample_frames(flat, positions).reshape(len(positions), *poses.shape[1:])


def _shown(value: str) -> str:
    """A name as the picture shows it: characters XML cannot hold replaced, long names cut short."""
    value = _NOT_XML.sub("\ufffd", str(value))
    return value if len(value) <= MAX_NAME_LENGTH else value[: MAX_NAME_LENGTH - 1] + "\u2026"


def _escape(value: str) -> str:
    """Text safe inside an element or a quoted attribute."""
    return html.escape(value, quote=True)


def _text(value: str) -> str:
    return _escape(_shown(value))


def _num(value: float, decimals: int = 2) -> str:
    """A number with fixed decimals (never '-0.00'), so the output is the same byte for byte."""
    return f"{round(float(value), decimals) + 0.0:.{decimals}f}"


def _sigma_panel(sigma: np.ndarray, n_components: int) -> list[str]:
    """σ(k) against k (the paper's Fig. 2): axes, ticks, the curve, n marked."""
    channel_count = sigma.size - 1
    last = sigma_range(sigma, n_components)

    def x(k: float) -> float:
        return _PLOT_LEFT + (_PLOT_RIGHT - _PLOT_LEFT) * k / last

    def y(value: float) -> float:
        return _PLOT_BOTTOM - (_PLOT_BOTTOM - _PLOT_TOP) * value

    out = ['<g class="sigma-panel">']
    shown = f"k = 0..{last} of K = {channel_count}" if last < channel_count else f"k = 0..K = {channel_count}"
    out.append(f'<text x="{_num(_PLOT_LEFT)}" y="{_num(_PLOT_TOP - 12)}" font-size="14">'
               f"\u03c3(k): share of the variance in the top k principal components ({shown})</text>")
    for tick in range(11):
        value = tick / 10
        out.append(f'<line x1="{_num(_PLOT_LEFT)}" y1="{_num(y(value))}" x2="{_num(_PLOT_RIGHT)}" '
                   f'y2="{_num(y(value))}" stroke="#dddddd" stroke-width="1"/>')
        out.append(f'<text x="{_num(_PLOT_LEFT - 8)}" y="{_num(y(value) + 4)}" text-anchor="end">'
                   f"{value:.1f}</text>")
    step = next(s for s in (1, 2, 5, 10, 20, 50, 100, 200, 500, 1000, 10**9) if last / s <= 15)
    for k in range(0, last + 1, step):
        out.append(f'<line x1="{_num(x(k))}" y1="{_num(_PLOT_BOTTOM)}" x2="{_num(x(k))}" '
                   f'y2="{_num(_PLOT_BOTTOM + 5)}" stroke="#000000" stroke-width="1"/>')
        out.append(f'<text x="{_num(x(k))}" y="{_num(_PLOT_BOTTOM + 19)}" text-anchor="middle">{k}</text>')
    out.append(f'<polyline class="axes" points="{_num(_PLOT_LEFT)},{_num(_PLOT_TOP)} {_num(_PLOT_LEFT)},'
               f'{_num(_PLOT_BOTTOM)} {_num(_PLOT_RIGHT)},{_num(_PLOT_BOTTOM)}" fill="none" stroke="#000000" '
               'stroke-width="1.2"/>')
    out.append(f'<text x="{_num((_PLOT_LEFT + _PLOT_RIGHT) / 2)}" y="{_num(_PLOT_BOTTOM + 40)}" '
               'text-anchor="middle" font-style="italic">k</text>')
    label_y = (_PLOT_TOP + _PLOT_BOTTOM) / 2
    out.append(f'<text x="{_num(_PLOT_LEFT - 48)}" y="{_num(label_y)}" text-anchor="middle" '
               f'transform="rotate(-90 {_num(_PLOT_LEFT - 48)} {_num(label_y)})">\u03c3(k)</text>')

    ks = range(last + 1)
    points = " ".join(f"{_num(x(k))},{_num(y(sigma[k]))}" for k in ks)
    out.append(f'<polyline class="sigma-curve" points="{points}" fill="none" stroke="#000000" stroke-width="1.6"/>')
    for k in ks:
        out.append(f'<circle class="sigma-point" data-k="{k}" data-sigma="{_num(sigma[k], 6)}" '
                   f'cx="{_num(x(k))}" cy="{_num(y(sigma[k]))}" r="2.5" fill="#000000">'
                   f"<title>k = {k}: \u03c3 = {_num(sigma[k], 4)}</title></circle>")

    n, value = n_components, float(sigma[n_components])
    nx, ny = x(n), y(value)
    label = f"n = {n}, \u03c3 = {_num(value, 3)}"
    if nx > _PLOT_RIGHT - 160:  # no room on the right: above left, where the curve is lower
        text_x, text_y, anchor = nx - 8, ny - 10, "end"
    elif n == 0:
        text_x, text_y, anchor = nx + 8, ny - 10, "start"
    else:  # below right, under the rising curve
        text_x, text_y, anchor = nx + 8, ny + 18, "start"
    out += [
        f'<g class="n-marker" data-n="{n}" data-sigma="{_num(value, 6)}">',
        f'<line x1="{_num(nx)}" y1="{_num(_PLOT_TOP)}" x2="{_num(nx)}" y2="{_num(_PLOT_BOTTOM)}" '
        f'stroke="{COLOR_N}" stroke-width="1.2" stroke-dasharray="5,4"/>',
        f'<line x1="{_num(_PLOT_LEFT)}" y1="{_num(ny)}" x2="{_num(nx)}" y2="{_num(ny)}" '
        f'stroke="{COLOR_N}" stroke-width="1" stroke-dasharray="2,3"/>',
        f'<circle cx="{_num(nx)}" cy="{_num(ny)}" r="5" fill="{COLOR_N}"/>',
        f'<text x="{_num(text_x)}" y="{_num(text_y)}" text-anchor="{anchor}" fill="{COLOR_N}" '
        f'font-weight="bold">{label}</text>',
        "</g>",
        "</g>",
    ]
    return out


def _legend(result: BlendResult) -> tuple[list[str], int]:
    """The three colours named, left to right, wrapping where a line is full; and its line count."""
    pair = result.pair
    recipe = result.recipe
    entries = [
        (COLOR_A, "1.8", f"A: {_shown(pair.clip_a.name)}" + (" (base)" if pair.base == "a" else "")),
        (COLOR_B, "1.8", f"B: {_shown(pair.clip_b.name)}" + (" (base)" if pair.base == "b" else "")),
        (COLOR_RESULT, "2.4", f"result: {_shown(recipe.name)} = {_shown(recipe.text)}, n = {result.n_components}"),
    ]
    out = ['<g class="legend">']
    left, line = _MARGIN, 0
    for color, width, label in entries:
        room = 36 + _CHARACTER_WIDTH * len(label) + 28
        if left > _MARGIN and left + room > WIDTH - _MARGIN:
            left, line = _MARGIN, line + 1
        y = _LEGEND_Y + line * _LEGEND_LINE
        out.append(f'<line x1="{_num(left)}" y1="{_num(y - 4)}" x2="{_num(left + 28)}" y2="{_num(y - 4)}" '
                   f'stroke="{color}" stroke-width="{width}" stroke-linecap="round"/>')
        out.append(f'<text x="{_num(left + 36)}" y="{_num(y)}">{_escape(label)}</text>')
        left += max(room, 260.0)  # columns line up when the names are short
    out.append("</g>")
    return out, line + 1


def _slot_width(count: int) -> float:
    return (WIDTH - 2 * _MARGIN) / min(count, FIGURES_PER_ROW)


@dataclass(frozen=True)
class _Layout:
    """Where the stick figures go: pixels per file unit, and the strip's rows."""

    strip_top: float  # below the legend
    scale: float
    shift: float  # file units added to every x, centring the figures' common extent in the slots
    top: float  # pixels from the row's top to its ground line
    row_height: float

    def ground(self, row: int) -> float:
        return self.strip_top + row * self.row_height + self.top


def _layout(strip_top: float, base_height: float, poses: list[np.ndarray], count: int) -> _Layout:
    """The base clip's height becomes the figure height, smaller if a pose would leave its
    slot (a long stride, an arm swung far, an exaggerated eq9) or sink far below the ground."""
    drawn = np.concatenate([p.reshape(-1, 2) for p in poses], axis=0)
    left, right = float(drawn[:, 0].min()), float(drawn[:, 0].max())
    top, bottom = max(float(drawn[:, 1].max()), 0.0), min(float(drawn[:, 1].min()), 0.0)
    limits = [_FIGURE_HEIGHT / base_height] if base_height > 0 else []
    if right > left:
        limits.append((_slot_width(count) - 8) / (right - left))
    if top > 0:
        limits.append((_FIGURE_HEIGHT + _HEADROOM) / top)
    if bottom < 0:
        limits.append(_BELOW_GROUND / -bottom)
    scale = min(limits) if limits else 1.0
    figure_top = 8 + scale * top
    return _Layout(strip_top, scale, -(left + right) / 2, figure_top, figure_top - scale * bottom + 40)


def _strip(frames: np.ndarray, frame_time: float, other_times: np.ndarray, other_label: str,
           layers: list[tuple[np.ndarray, tuple[tuple[int, int], ...], str, str, str]],
           layout: _Layout) -> list[str]:
    """The stick figures, one slot per frame, rows of FIGURES_PER_ROW, each row on a ground line."""
    slot = _slot_width(len(frames))
    scale = layout.scale
    out = ['<g class="strip" stroke-linecap="round">']
    rows = -(-len(frames) // FIGURES_PER_ROW)
    for row in range(rows):
        ground = layout.ground(row)
        count = min(FIGURES_PER_ROW, len(frames) - row * FIGURES_PER_ROW)
        out.append(f'<line class="ground" x1="{_num(_MARGIN)}" y1="{_num(ground)}" '
                   f'x2="{_num(_MARGIN + count * slot)}" y2="{_num(ground)}" stroke="#888888" stroke-width="1.2"/>')
    for index, frame in enumerate(frames):
        row, column = divmod(index, FIGURES_PER_ROW)
        ground = layout.ground(row)
        centre = _MARGIN + (column + 0.5) * slot + scale * layout.shift
        out.append(f'<g class="figure" data-frame="{int(frame)}">')
        for poses, bones, name, color, width in layers:
            pose = poses[index]
            out.append(f'<g class="pose pose-{name}" stroke="{color}" stroke-width="{width}">')
            for child, parent in bones:
                (x1, y1), (x2, y2) = pose[child], pose[parent]
                if math.hypot(x2 - x1, y2 - y1) * scale < 1e-3:
                    continue  # a bone seen end-on, or of zero length (CMU's hip joints), draws nothing
                out.append(f'<line x1="{_num(centre + scale * x1)}" y1="{_num(ground - scale * y1)}" '
                           f'x2="{_num(centre + scale * x2)}" y2="{_num(ground - scale * y2)}"/>')
            out.append("</g>")
        middle = _MARGIN + (column + 0.5) * slot
        out.append(f'<text x="{_num(middle)}" y="{_num(ground + 17)}" text-anchor="middle" font-size="11">'
                   f"frame {int(frame)}, {_num(frame * frame_time)} s</text>")
        out.append(f'<text x="{_num(middle)}" y="{_num(ground + 31)}" text-anchor="middle" font-size="11" '
                   f'fill="#555555">{other_label} at {_num(other_times[index])} s</text>')
        out.append("</g>")
    out.append("</g>")
    return out
