"""The batch preview picture: the σ(k) curve with n marked and the stick figures, as plain SVG."""

import math
import xml.etree.ElementTree as ET
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from pca_blend.core.rotations.euler import axis_rotation, euler_to_matrix, matrix_to_euler
from pca_blend.core.method.blend import BlendSettings, blend_clips
from pca_blend.core.io.bvh import read_bvh
from pca_blend.core.errors import PcaBlendError
from pca_blend.core.io.svg import (
    COLOR_A, COLOR_B, COLOR_RESULT, FIGURES_PER_ROW, MAX_FIGURES, preview_frames, preview_svg, side_view,
    sigma_range, travel_direction,
)

ROOT = Path(__file__).resolve().parent.parent
SAMPLES = ROOT / "sample_bvh"
DOCS_PREVIEW = ROOT / "docs" / "preview.svg"
SVG = "{http://www.w3.org/2000/svg}"
REAL_PAIRS = [("131_01.bvh", "131_02.bvh"), ("142_05_EDIT_LOOP.bvh", "142_08_EDIT_LOOP.bvh"),
              ("137_33_EDIT_LOOP.bvh", "137_38_EDIT_LOOP.bvh")]


@pytest.fixture(scope="module")
def walks():
    return read_bvh(SAMPLES / "walk_a.bvh"), read_bvh(SAMPLES / "walk_b.bvh")


@pytest.fixture(scope="module")
def result(walks):
    return blend_clips(*walks)


def _svg(result, **options) -> ET.Element:
    return ET.fromstring(preview_svg(result, **options))


def _with_class(root: ET.Element, tag: str, name: str) -> list[ET.Element]:
    return [e for e in root.iter(SVG + tag) if name in (e.get("class") or "").split()]


def _figures(root: ET.Element) -> list[ET.Element]:
    return _with_class(root, "g", "figure")


def _lines(element: ET.Element) -> np.ndarray:
    """(L, 4) x1, y1, x2, y2 of every line inside ``element``."""
    return np.array([[float(line.get(k)) for k in ("x1", "y1", "x2", "y2")] for line in element.iter(SVG + "line")])


def _poses(figure: ET.Element) -> dict[str, ET.Element]:
    return {pose.get("class").split()[1]: pose for pose in figure if pose.tag == SVG + "g"}


def _polyline(root: ET.Element, name: str) -> np.ndarray:
    (curve,) = _with_class(root, "polyline", name)
    return np.array([[float(v) for v in point.split(",")] for point in curve.get("points").split()])


def _texts(root: ET.Element) -> list[str]:
    return ["".join(text.itertext()) for text in root.iter(SVG + "text")]


def _turned(clip, angle: float):
    """The clip turned by ``angle`` about the vertical through the file's origin."""
    skeleton = clip.skeleton
    columns = skeleton.channel_columns(0)
    channels = skeleton.joints[0].channels
    position = [columns[channels.index(c)] for c in ("Xposition", "Yposition", "Zposition")]
    rotation = [c for c, name in zip(columns, channels) if name.endswith("rotation")]
    order = skeleton.joints[0].rotation_order
    turn = axis_rotation(np.array(angle), "Y")
    motion = clip.motion.copy()
    motion[:, position] = motion[:, position] @ turn.T
    motion[:, rotation] = matrix_to_euler(turn @ euler_to_matrix(motion[:, rotation], order), order)
    return clip.with_motion(motion)


# The picture as a whole

def test_preview_is_an_svg_with_width_height_and_viewbox(result):
    root = _svg(result)
    assert root.tag == SVG + "svg"
    width, height = float(root.get("width")), float(root.get("height"))
    assert root.get("viewBox") == f"0 0 {root.get('width')} {root.get('height')}"
    assert 900 <= width <= 1200 and height > 0


def test_preview_is_the_same_text_every_time(walks, result):
    assert preview_svg(result) == preview_svg(blend_clips(*walks))


def test_docs_preview_is_the_samples_preview_with_default_settings(result):
    assert DOCS_PREVIEW.is_file(), f"{DOCS_PREVIEW} is missing"
    assert DOCS_PREVIEW.read_text(encoding="utf-8") == preview_svg(result), (
        "docs/preview.svg is out of date; write it again with: python -c \"from pathlib import Path; "
        "from pca_blend.core.io.bvh import read_bvh; from pca_blend.core.method.blend import blend_clips; "
        "from pca_blend.core.io.svg import preview_svg; Path('docs/preview.svg').write_text(preview_svg("
        "blend_clips(read_bvh('sample_bvh/walk_a.bvh'), read_bvh('sample_bvh/walk_b.bvh'))))\""
    )


def test_names_with_markup_characters_keep_the_svg_well_formed(walks):
    walk_a, walk_b = walks
    name_a, name_b = "a&b<c>", "it's \"quoted\" & </text>"
    named = blend_clips(replace(walk_a, name=name_a), replace(walk_b, name=name_b))
    texts = _texts(_svg(named))
    assert f"A: {name_a}" in texts
    assert f"B: {name_b} (base)" in texts


def test_characters_xml_cannot_hold_are_replaced(walks):
    walk_a, walk_b = walks
    named = blend_clips(replace(walk_a, name="bell\x07 and nul\x00"), walk_b)
    assert "A: bell\ufffd and nul\ufffd" in _texts(_svg(named))


def test_long_names_are_cut_short(walks):
    walk_a, walk_b = walks
    named = blend_clips(replace(walk_a, name="x" * 200), walk_b)
    (label,) = [t for t in _texts(_svg(named)) if t.startswith("A: ")]
    assert label == "A: " + "x" * 59 + "\u2026"


# The σ curve

def test_sigma_points_are_the_analysis_sigma_rising_from_zero(result):
    root = _svg(result)
    points = _with_class(root, "circle", "sigma-point")
    ks = [int(p.get("data-k")) for p in points]
    values = np.array([float(p.get("data-sigma")) for p in points])
    assert ks == list(range(len(points)))
    np.testing.assert_allclose(values, result.analysis.sigma[: len(points)], atol=5e-7)
    assert np.all(np.diff(values) >= 0) and values[0] == 0.0


def test_sigma_curve_rises_on_the_page_through_its_points(result):
    root = _svg(result)
    curve = _polyline(root, "sigma-curve")
    dots = np.array([[float(p.get("cx")), float(p.get("cy"))] for p in _with_class(root, "circle", "sigma-point")])
    np.testing.assert_array_equal(curve, dots)
    assert np.all(np.diff(curve[:, 0]) > 0)
    assert np.all(np.diff(curve[:, 1]) <= 0)  # SVG's y grows downwards


def test_sigma_curve_drawn_to_k_ends_at_sigma_one_on_the_top_gridline(walks):
    channel_count = walks[0].skeleton.rotation_columns().size
    full = blend_clips(*walks, BlendSettings(n_components=channel_count - 1))
    root = _svg(full)
    points = _with_class(root, "circle", "sigma-point")
    assert int(points[-1].get("data-k")) == channel_count
    assert float(points[-1].get("data-sigma")) == 1.0
    gridlines = [float(line.get("y1")) for line in _with_class(root, "g", "sigma-panel")[0].iter(SVG + "line")
                 if line.get("stroke") == "#dddddd"]
    assert _polyline(root, "sigma-curve")[-1, 1] == min(gridlines)


def test_sigma_range_stops_where_sigma_reaches_0999_but_not_before_n_plus_2():
    sigma = np.array([0.0, 0.5, 0.9, 0.99, 0.9995, 0.9999, 1.0, 1.0])
    assert sigma_range(sigma, 1) == 4
    assert sigma_range(sigma, 3) == 5
    assert sigma_range(sigma, 6) == 7  # n + 2 would pass K
    assert sigma_range(np.array([0.0, 0.4, 0.7, 1.0]), 0) == 3


def test_n_marker_names_n_and_its_sigma(result):
    root = _svg(result)
    (marker,) = _with_class(root, "g", "n-marker")
    assert int(marker.get("data-n")) == result.n_components
    label = "".join(marker.find(SVG + "text").itertext())
    assert label == f"n = {result.n_components}, \u03c3 = {result.sigma:.3f}"
    (dot,) = marker.iter(SVG + "circle")
    (point,) = [p for p in _with_class(root, "circle", "sigma-point") if int(p.get("data-k")) == result.n_components]
    assert (dot.get("cx"), dot.get("cy")) == (point.get("cx"), point.get("cy"))


# The stick figures

def test_one_figure_slot_per_requested_frame(result):
    frames = [int(f.get("data-frame")) for f in _figures(_svg(result, figures=5))]
    last = result.pair.base_clip.frame_count - 1
    assert frames == [round(last * i / 4) for i in range(5)]


def test_every_draws_one_figure_per_interval_of_the_base_clip(result):
    base = result.pair.base_clip  # B: 240 frames at 60 fps
    frames = [int(f.get("data-frame")) for f in _figures(_svg(result, every=0.5))]
    assert frames == [round(i * 0.5 / base.frame_time) for i in range(8)]


def test_more_figures_than_a_row_holds_wrap_onto_more_ground_lines(result):
    root = _svg(result, figures=20)
    assert len(_figures(root)) == 20
    assert len(_with_class(root, "line", "ground")) == 3


def test_figures_never_outnumber_the_clip_frames():
    np.testing.assert_array_equal(preview_frames(3, 0.1, figures=8), [0, 1, 2])
    np.testing.assert_array_equal(preview_frames(3, 0.1, figures=1), [0])


@pytest.mark.parametrize("options", [
    {"figures": 0}, {"figures": MAX_FIGURES + 1}, {"figures": 2.5}, {"figures": True},
    {"every": 0.0}, {"every": -1.0}, {"every": float("nan")}, {"every": "often"}, {"every": 0.01},
])
def test_bad_figure_counts_and_intervals_are_refused(result, options):
    with pytest.raises(PcaBlendError, match="preview"):
        preview_svg(result, **options)


def test_every_figure_overlays_a_b_and_the_result_in_three_colours_result_last(result):
    for figure in _figures(_svg(result)):
        poses = [pose for pose in figure if pose.tag == SVG + "g"]
        assert [pose.get("class") for pose in poses] == ["pose pose-a", "pose pose-b", "pose pose-result"]
        assert [pose.get("stroke") for pose in poses] == [COLOR_A, COLOR_B, COLOR_RESULT]
        assert all(len(_lines(pose)) > 10 for pose in poses)


def test_legend_names_both_clips_the_base_and_the_recipe_with_n(result):
    texts = _texts(_with_class(_svg(result), "g", "legend")[0])
    assert texts == ["A: walk_a", "B: walk_b (base)",
                     f"result: eq11 = A.top + B.rest - mean, n = {result.n_components}"]


@pytest.mark.parametrize("base", ["a", "b"])
def test_a_result_equal_to_its_base_is_drawn_exactly_over_it(walks, base):
    blended = blend_clips(*walks, BlendSettings(base=base))
    same = replace(blended, clip=replace(blended.pair.base_clip, name=blended.name))
    for figure in _figures(_svg(same)):
        poses = _poses(figure)
        np.testing.assert_array_equal(_lines(poses["pose-result"]), _lines(poses[f"pose-{base}"]))


def test_a_clip_blended_with_itself_draws_a_and_b_on_one_another(walks):
    walk_a = walks[0]
    itself = blend_clips(walk_a, replace(walk_a, name="again"), BlendSettings(align="resample"))
    for figure in _figures(_svg(itself)):
        poses = _poses(figure)
        np.testing.assert_allclose(_lines(poses["pose-b"]), _lines(poses["pose-a"]), atol=0.011)


def test_the_other_clip_is_drawn_at_its_paired_time_not_at_the_base_frame(walks):
    walk_a = walks[0].with_motion(walks[0].motion[:201])
    # B is A at half the frame rate: stretched onto A, B's frame f / 2 is A's frame f.
    half = replace(walk_a, name="half", motion=walk_a.motion[::2], frame_time=2 * walk_a.frame_time)
    paired = blend_clips(walk_a, half, BlendSettings(base="a", align="resample"))
    figures = _figures(_svg(paired, figures=5))  # frames 0, 50, ..., 200: all even
    assert [int(f.get("data-frame")) for f in figures] == [0, 50, 100, 150, 200]
    for figure in figures:
        poses = _poses(figure)
        np.testing.assert_allclose(_lines(poses["pose-b"]), _lines(poses["pose-a"]), atol=0.011)
    texts = _texts(_svg(paired, figures=5))
    assert "B at 2.00 s" in texts and "frame 100, 2.00 s" in texts


def test_turning_both_clips_about_the_vertical_leaves_the_figures_as_they_were(walks):
    turned = [_turned(clip, math.radians(75.0)) for clip in walks]
    before, after = _svg(blend_clips(*walks)), _svg(blend_clips(*turned))
    for figure_before, figure_after in zip(_figures(before), _figures(after), strict=True):
        np.testing.assert_allclose(_lines(figure_after), _lines(figure_before), atol=0.011)


def _check_inside_slots(root: ET.Element) -> None:
    """Every figure's lines lie in its own slot: between its neighbours, above the labels."""
    grounds = sorted(_with_class(root, "line", "ground"), key=lambda line: float(line.get("y1")))
    figures = _figures(root)
    (title,) = [t for t in root.iter(SVG + "text") if (t.text or "").startswith("Side view")]
    per_row = min(FIGURES_PER_ROW, len(figures))
    for index, figure in enumerate(figures):
        row, column = divmod(index, per_row)
        ground = grounds[row]
        left, right = float(ground.get("x1")), float(ground.get("x2"))
        count = min(per_row, len(figures) - row * per_row)
        slot = (right - left) / count
        lines = _lines(figure)
        xs, ys = lines[:, [0, 2]], lines[:, [1, 3]]
        assert xs.min() >= left + column * slot and xs.max() <= left + (column + 1) * slot
        # Below the previous row's labels, or below the strip's title.
        top = float(grounds[row - 1].get("y1")) + 35 if row else float(title.get("y"))
        assert ys.max() <= float(ground.get("y1")) + 15 and ys.min() >= top


def test_sample_figures_stay_inside_their_slots(result):
    _check_inside_slots(_svg(result))
    _check_inside_slots(_svg(result, figures=12))


@pytest.mark.parametrize("names", REAL_PAIRS, ids=lambda names: names[0])
@pytest.mark.parametrize("recipe", ["eq9", "eq11"])
def test_real_pair_previews_are_well_formed_with_figures_inside_their_slots(mocap, names, recipe):
    clip_a, clip_b = (read_bvh(mocap / name) for name in names)
    root = _svg(blend_clips(clip_a, clip_b, BlendSettings(recipe=recipe)))
    assert len(_figures(root)) == 8
    _check_inside_slots(root)


def test_travel_direction_is_the_root_path_seen_from_the_clip_heading():
    path = np.stack([np.arange(5.0), np.zeros(5), np.zeros(5)], axis=1)  # along +X
    assert math.isclose(_travel(path, 0.0), math.pi / 2, abs_tol=1e-12)
    assert math.isclose(_travel(path, math.pi / 2), 0.0, abs_tol=1e-12)  # facing +X: straight ahead
    assert _travel(np.zeros((5, 3)), 0.3) == 0.0  # standing still: the root's own forward


def _travel(path: np.ndarray, heading: float) -> float:
    return travel_direction(path, np.full(len(path), heading))


def test_side_view_draws_the_direction_of_travel_to_the_right_and_up_as_up():
    # One frame, root at (5, 90, 7) facing +X and walking that way; a point 10 ahead, 20 up.
    root = np.array([[5.0, 90.0, 7.0]])
    points = np.array([[[5.0, 90.0, 7.0], [15.0, 110.0, 7.0]]])
    view = side_view(points, root, np.array([math.pi / 2]), 0.0, ground=10.0)
    np.testing.assert_allclose(view, [[[0.0, 80.0], [10.0, 100.0]]], atol=1e-12)
