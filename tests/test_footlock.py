"""Feet kept planted: a two-bone IK over the base clip's contacts, eased in and out, with the
bone lengths, the knee's bend and the rest of the clip left as they were; the root lowered
only as far and as fast as the legs need; no foot in the floor; any up axis, motion root and
number of feet."""

from dataclasses import replace
from functools import lru_cache

import numpy as np
import pytest

from conftest import SAMPLE_DIR, mocap_dir
from pca_blend.core.cleanup.footlock import (
    DROP_SECONDS,
    EASE_SECONDS,
    MAX_SINK,
    default_drop_frames,
    default_ease_frames,
    ground_levels,
    lock_feet,
)
from pca_blend.core.cleanup.legik import SOFT_REACH
from pca_blend.core.cleanup.lockfigures import (
    knee_angular_speed,
    lock_figures,
    root_vertical_acceleration,
    sink_below_floor,
)
from pca_blend.core.errors import PcaBlendError
from pca_blend.core.gait.contacts import Foot, detect_contacts, find_feet, foot_skate, leg_length
from pca_blend.core.io.bvh import read_bvh
from pca_blend.core.method.blend import BlendSettings, blend_clips
from pca_blend.core.motion.clip import Clip, Joint, Skeleton
from pca_blend.core.motion.kinematics import joint_transforms
from pca_blend.core.rotations.euler import euler_to_matrix, matrix_to_euler
from pca_blend.core.rotations.so3 import geodesic_angle, log

REAL_PAIRS = {
    "131": ("131_01.bvh", "131_02.bvh"),
    "142": ("142_05_EDIT_LOOP.bvh", "142_08_EDIT_LOOP.bvh"),
    "137": ("137_33_EDIT_LOOP.bvh", "137_38_EDIT_LOOP.bvh"),
}
RECIPES = ("eq9", "eq10", "eq11", "eq12", "eq13")
HELD_RECIPES = ("eq10", "eq11", "eq12", "eq13")  # the issue holds these to its targets; eq9 is reported


def _params(recipes=None):
    """The samples and every real pair (marked mocap), with each recipe if given."""
    params = []
    for source in ("samples",) + tuple(REAL_PAIRS):
        marks = () if source == "samples" else (pytest.mark.mocap,)
        if recipes is None:
            params.append(pytest.param(source, id=source, marks=marks))
        else:
            params += [pytest.param(source, recipe, id=f"{source}-{recipe}", marks=marks) for recipe in recipes]
    return params


SOURCES = _params()
EVERY_CASE = _params(RECIPES)
HELD_CASES = _params(HELD_RECIPES)
# The issue's bounds: root acceleration and knee speed at most this times the base's and the
# faster input's.
ACCELERATION_RATIO = 1.5
KNEE_SPEED_RATIO = 1.5


def inputs(source: str):
    """Clips A and B of a pair; real pairs skip without $PCA_BLEND_MOCAP_DIR."""
    if source == "samples":
        return read_bvh(SAMPLE_DIR / "walk_a.bvh"), read_bvh(SAMPLE_DIR / "walk_b.bvh")
    folder = mocap_dir()
    if folder is None:
        pytest.skip("PCA_BLEND_MOCAP_DIR is not set to a folder of real clips")
    return _real(str(folder), source)


@lru_cache(maxsize=None)
def _real(folder: str, source: str):
    name_a, name_b = REAL_PAIRS[source]
    return read_bvh(f"{folder}/{name_a}"), read_bvh(f"{folder}/{name_b}")


class Case:
    """A default blend (base b, lock off) locked on the base's contacts above the base's floor."""

    def __init__(self, source: str, recipe: str):
        a, b = inputs(source)
        self.inputs = (a, b)
        self.base = b
        self.feet = find_feet(b.skeleton)
        self.contacts = detect_contacts(b, self.feet)
        self.floor = ground_levels(b, self.feet)
        self.result = blend_clips(a, b, BlendSettings(recipe=recipe, foot_lock=False)).clip
        self.lock = lock_feet(self.result, self.contacts, self.feet, floor=self.floor)
        self.before = joint_transforms(self.result)
        self.after = joint_transforms(self.lock.clip)
        self.leg = min(leg_length(b.skeleton, foot) for foot in self.feet)

    def figures(self) -> dict:
        return lock_figures(self.base, self.inputs, self.result, self.lock, self.feet)


_cases: dict = {}


def case(source: str, recipe: str) -> Case:
    inputs(source)  # skips before anything is cached
    if (source, recipe) not in _cases:
        _cases[(source, recipe)] = Case(source, recipe)
    return _cases[(source, recipe)]


def samples_result(recipe: str = "eq11"):
    return case("samples", recipe)


def bend_normal(positions: np.ndarray, foot) -> np.ndarray:
    """(F, 3) thigh x shin: the side the knee bends to, as long as sin(bend) * bone lengths."""
    thigh = positions[:, foot.knee] - positions[:, foot.hip]
    return np.cross(thigh, positions[:, foot.ankle] - positions[:, foot.knee])


def dilate(mask: np.ndarray, frames: int) -> np.ndarray:
    """(F,) True within ``frames`` frames of a True."""
    return np.convolve(mask.astype(float), np.ones(2 * frames + 1), mode="same") > 0.5


def runs(contact: np.ndarray) -> list[tuple[int, int]]:
    edges = np.diff(np.concatenate([[0], contact.astype(int), [0]]))
    return list(zip(np.flatnonzero(edges == 1), np.flatnonzero(edges == -1)))


# -- the legs -------------------------------------------------------------------------------


@pytest.mark.parametrize("source, recipe", EVERY_CASE)
def test_bone_lengths_stay_as_they_were(source, recipe):
    c = case(source, recipe)
    (before, _), (after, _) = c.before, c.after
    for foot in c.feet:
        for upper, lower in ((foot.hip, foot.knee), (foot.knee, foot.ankle)):
            length_before = np.linalg.norm(before[:, lower] - before[:, upper], axis=-1)
            length_after = np.linalg.norm(after[:, lower] - after[:, upper], axis=-1)
            assert np.abs(length_after - length_before).max() < 1e-9


@pytest.mark.parametrize("source, recipe", EVERY_CASE)
def test_the_ankle_stays_on_its_planted_point_on_every_contact_frame_it_can_reach(source, recipe):
    c = case(source, recipe)
    positions = c.after[0]
    for k, foot in enumerate(c.feet):
        reached = c.contacts[:, k] & ~c.lock.unreached[:, k]
        miss = np.linalg.norm(positions[reached, foot.ankle] - c.lock.targets[reached, k], axis=-1)
        assert reached.sum() > 0.5 * c.contacts[:, k].sum()
        assert miss.max() < 1e-9 * c.leg


@pytest.mark.parametrize("source", SOURCES)
def test_each_run_is_planted_where_the_results_ankle_is_at_the_runs_middle_frame_lifted_out_of_the_floor(source):
    c = case(source, "eq11")
    positions = c.before[0]
    up = np.array([0.0, 1.0, 0.0])
    for k, foot in enumerate(c.feet):
        for start, stop in runs(c.contacts[:, k]):
            middle = (start + stop - 1) // 2
            lift = c.lock.lift[start, k]
            assert np.all(c.lock.lift[start:stop, k] == lift)
            expected = positions[middle, foot.ankle] + lift * up
            assert np.array_equal(c.lock.targets[start:stop, k], np.repeat(expected[None], stop - start, 0))
        assert np.isnan(c.lock.targets[~c.contacts[:, k], k]).all()


@pytest.mark.parametrize("source", SOURCES)
def test_a_planted_foot_is_lifted_only_as_far_as_it_would_sink_beyond_the_allowance(source):
    c = case(source, "eq11")
    sink = sink_below_floor(c.lock.clip, c.feet, c.floor)
    allowed = MAX_SINK * c.leg
    lifted = 0
    for k in range(len(c.feet)):
        for start, stop in runs(c.contacts[:, k]):
            reached = ~c.lock.unreached[start:stop, k]
            deepest = sink[start:stop, k][reached].max(initial=-np.inf)
            if c.lock.lift[start, k] > 0.0:  # lifted: then it stands exactly at the allowance
                lifted += 1
                assert abs(deepest - allowed) < 1e-9 * c.leg
            else:
                assert deepest <= allowed + 1e-9 * c.leg
    print(f"{source}: {lifted} runs lifted out of the floor")


@pytest.mark.parametrize("source", SOURCES)
def test_the_foot_keeps_its_planted_orientation_over_a_run(source):
    c = case(source, "eq11")
    before, after = c.before[1], c.after[1]
    for k, foot in enumerate(c.feet):
        for start, stop in runs(c.contacts[:, k]):
            middle = (start + stop - 1) // 2
            assert np.abs(after[start:stop, foot.ankle] - before[middle, foot.ankle]).max() < 1e-9


def test_without_holding_the_orientation_the_foot_keeps_the_results_own():
    c = samples_result()
    lock = lock_feet(c.result, c.contacts, c.feet, floor=c.floor, hold_orientation=False)
    positions, orientations = joint_transforms(lock.clip)
    for k, foot in enumerate(c.feet):
        on_runs = c.contacts[:, k] | lock.ease[:, k]
        assert np.abs(orientations[on_runs, foot.ankle] - c.before[1][on_runs, foot.ankle]).max() < 1e-9
        reached = c.contacts[:, k] & ~lock.unreached[:, k]
        assert np.linalg.norm(positions[reached, foot.ankle] - lock.targets[reached, k], axis=-1).max() < 1e-9 * c.leg


def _leg_chain(skeleton, foot) -> list[int]:
    """The knee and every joint above it: what turns the thigh or the shin."""
    chain, joint = [], foot.knee
    while joint >= 0:
        chain.append(joint)
        joint = skeleton.joints[joint].parent
    return chain


def _global_speed(clip, joints) -> np.ndarray:
    """(F - 1, len(joints)) turn of each joint's global orientation per second, °/s."""
    orientations = joint_transforms(clip)[1][:, joints]
    return np.degrees(geodesic_angle(orientations[:-1], orientations[1:])) / clip.frame_time


@pytest.mark.parametrize("source, recipe", HELD_CASES)
def test_the_knee_turns_at_most_one_and_a_half_times_as_fast_as_the_faster_inputs_knee(source, recipe):
    c = case(source, recipe)
    figures = c.figures()
    limit = KNEE_SPEED_RATIO * max(figures["input_knee_speed_max_deg_per_s"])
    speed = knee_angular_speed(c.lock.clip, c.feet)
    print(f"{source} {recipe}: knee {figures['knee_speed_max_deg_per_s']:.0f} deg/s, raw blend "
          f"{figures['raw_knee_speed_max_deg_per_s']:.0f}, inputs {figures['input_knee_speed_max_deg_per_s']}")
    # Never faster than the bound or than the raw blend's own fastest knee...
    assert speed.max() <= max(limit, figures["raw_knee_speed_max_deg_per_s"])
    # ...and within the bound wherever the raw blend does not itself jump: a joint from the
    # root to the knee turning faster than 1.5 times it does in either input (CMU 131's
    # blends do, in the pelvis: the hip then moves 4% of a leg in one frame).
    for k, foot in enumerate(c.feet):
        chain = _leg_chain(c.base.skeleton, foot)
        fastest = np.maximum(*(_global_speed(clip, chain).max(axis=0) for clip in c.inputs))
        jumps = np.any(_global_speed(c.result, chain) > 1.5 * fastest, axis=1)
        near_jump = dilate(jumps, c.lock.ease_frames)
        assert speed[~near_jump, k].max() <= limit
        print(f"  {foot.side}: {jumps.sum()} frames where the raw blend jumps")


def _usual_bend(clip, foot) -> np.ndarray:
    """(3,) the knee's usual bend axis in the thigh's frame: the mean of thigh x shin there."""
    positions, orientations = joint_transforms(clip)
    local = np.einsum("fji,fj->fi", orientations[:, foot.hip], bend_normal(positions, foot)).sum(axis=0)
    return local / np.linalg.norm(local)


@pytest.mark.parametrize("source, recipe", EVERY_CASE)
def test_the_knee_bends_the_way_it_bent_before_and_never_backwards(source, recipe):
    c = case(source, recipe)
    (before, turns), (after, _) = c.before, c.after
    clearly_bent = np.sin(np.radians(10.0)) * c.leg**2 / 4  # |thigh x shin| of a 10 degree bend, about
    for k, foot in enumerate(c.feet):
        # Forward: the side this leg's knee bends to over the clip (some blends bend it
        # backwards on some frames, never on most).
        forward = np.einsum("fij,j->fi", turns[:, foot.hip], _usual_bend(c.result, foot))
        normal_before, normal_after = bend_normal(before, foot), bend_normal(after, foot)
        locked = c.contacts[:, k] & (np.linalg.norm(normal_after, axis=-1) > clearly_bent)
        assert np.all(np.sum(normal_after[locked] * forward[locked], axis=-1) > 0.0)
        bent_forward = (np.sum(normal_before * forward, axis=-1) > 0.0) & (
            np.linalg.norm(normal_before, axis=-1) > clearly_bent)
        same = locked & bent_forward
        assert same.any()
        assert np.all(np.sum(normal_after[same] * normal_before[same], axis=-1) > 0.0)


# -- the root -------------------------------------------------------------------------------


@pytest.mark.parametrize("source, recipe", EVERY_CASE)
def test_the_root_drops_by_at_most_five_percent_of_a_leg_and_only_by_its_y_channel(source, recipe):
    c = case(source, recipe)
    skeleton = c.result.skeleton
    assert c.lock.root_drop.min() >= 0.0
    assert c.lock.root_drop.max() <= 0.05 * c.leg * (1.0 + 1e-12)
    y = skeleton.channel_columns(0)[list(skeleton.joints[0].channels).index("Yposition")]
    assert np.abs(c.lock.clip.motion[:, y] - (c.result.motion[:, y] - c.lock.root_drop)).max() < 1e-12
    others = np.setdiff1d(skeleton.position_columns(), [y])
    assert np.array_equal(c.lock.clip.motion[:, others], c.result.motion[:, others])


@pytest.mark.parametrize("source, recipe", EVERY_CASE)
def test_the_drop_covers_every_frames_need_and_is_zero_far_from_any(source, recipe):
    c = case(source, recipe)
    assert np.all(c.lock.root_drop >= c.lock.need)
    far = ~dilate(c.lock.need > 0.0, 2 * c.lock.drop_frames)
    assert np.array_equal(c.lock.root_drop[far], np.zeros(np.count_nonzero(far)))
    # Only contact frames ask for a drop.
    assert not np.any(c.lock.need[~c.contacts.any(axis=1)])


@pytest.mark.parametrize("source, recipe", EVERY_CASE)
def test_the_roots_vertical_acceleration_stays_within_one_and_a_half_times_the_bases(source, recipe):
    c = case(source, recipe)
    figures = c.figures()
    print(f"{source} {recipe}: p95 {figures['root_acceleration_p95']:.1f} vs base "
          f"{figures['base_root_acceleration_p95']:.1f} units/s², drop up to "
          f"{100 * figures['root_drop_max_leg_lengths']:.1f}% of a leg on {figures['root_drop_frames']} frames")
    result = np.percentile(root_vertical_acceleration(c.lock.clip), 95)
    base = np.percentile(root_vertical_acceleration(c.base), 95)
    assert result <= ACCELERATION_RATIO * base


def test_a_one_frame_need_gives_a_drop_as_wide_as_the_window_and_no_wider():
    c = samples_result()
    contacts = np.zeros_like(c.contacts)
    contacts[100:130, 0] = True
    lock = lock_feet(c.result, contacts, c.feet, floor=c.floor)
    needed = np.flatnonzero(lock.need > 0.0)
    assert needed.size and lock.drop_frames == default_drop_frames(c.result.frame_time)
    dropped = np.flatnonzero(lock.root_drop > 0.0)
    assert dropped.min() >= needed.min() - 2 * lock.drop_frames
    assert dropped.max() <= needed.max() + 2 * lock.drop_frames
    assert default_drop_frames(c.result.frame_time) == round(DROP_SECONDS / c.result.frame_time)


def test_a_smaller_drop_limit_is_kept_and_none_keeps_the_root():
    c = samples_result()
    assert lock_feet(c.result, c.contacts, c.feet, max_root_drop=0.01).root_drop.max() <= 0.01 * c.leg * (1 + 1e-12)
    still = lock_feet(c.result, c.contacts, c.feet, max_root_drop=0.0)
    assert np.array_equal(still.root_drop, np.zeros(c.result.frame_count))


def test_lowering_the_root_brings_targets_into_reach():
    c = samples_result()
    still = lock_feet(c.result, c.contacts, c.feet, floor=c.floor, max_root_drop=0.0)
    assert c.lock.root_drop.max() > 0.0
    assert c.lock.unreached_frames < still.unreached_frames


def test_a_target_out_of_reach_is_reached_for_with_a_nearly_straight_leg():
    c = samples_result()
    contacts = np.zeros_like(c.contacts)
    contacts[:, 0] = True  # the left foot held all clip long: the walk leaves it far behind
    lock = lock_feet(c.result, contacts, c.feet)
    foot = c.feet[0]
    positions, _ = joint_transforms(lock.clip)
    assert np.isfinite(lock.clip.motion).all()
    far = lock.unreached[:, 0]
    assert far.sum() > 0.5 * c.result.frame_count
    to_ankle = positions[far, foot.ankle] - positions[far, foot.hip]
    to_target = lock.targets[far, 0] - positions[far, foot.hip]
    cos = np.sum(to_ankle * to_target, -1) / (np.linalg.norm(to_ankle, axis=-1) * np.linalg.norm(to_target, axis=-1))
    assert cos.min() > 1.0 - 1e-12  # the leg points at the target
    reach = (np.linalg.norm(positions[far, foot.knee] - positions[far, foot.hip], axis=-1)
             + np.linalg.norm(positions[far, foot.ankle] - positions[far, foot.knee], axis=-1))
    assert np.all(np.linalg.norm(to_ankle, axis=-1) >= (1.0 - SOFT_REACH) * reach)


# -- the floor ------------------------------------------------------------------------------


@pytest.mark.parametrize("source, recipe", EVERY_CASE)
def test_no_foot_sinks_more_than_two_percent_of_a_leg_below_the_bases_floor(source, recipe):
    c = case(source, recipe)
    figures = c.figures()
    print(f"{source} {recipe}: deepest sink {figures['sink_max_leg_lengths']:.3f} leg lengths "
          f"(raw blend {figures['raw_sink_max_leg_lengths']:.3f})")
    sink = sink_below_floor(c.lock.clip, c.feet, c.floor) / c.leg
    assert sink[~c.lock.unreached].max() <= MAX_SINK + 1e-9
    assert figures["sink_max_leg_lengths"] <= MAX_SINK + 1e-9


def test_a_foot_in_the_floor_off_its_runs_is_raised_to_the_allowance_keeping_its_orientation():
    c = samples_result("eq11")  # A's legs on B's root path: the swing feet go through the floor
    raw_sink = sink_below_floor(c.result, c.feet, c.floor)
    sink = sink_below_floor(c.lock.clip, c.feet, c.floor)
    raised = ~c.contacts & (c.lock.lift > 0.0)
    free = raised & ~c.lock.ease  # there the foot's orientation before the raise is the blend's own
    assert free.any()
    assert np.abs(sink[raised] - MAX_SINK * c.leg).max() < 1e-9 * c.leg
    for k, foot in enumerate(c.feet):
        # Off the runs and eases the foot is the blend's, lowered with the root: raised by
        # what that sinks beyond the allowance.
        lowered = raw_sink[free[:, k], k] + c.lock.root_drop[free[:, k]]
        assert np.abs(c.lock.lift[free[:, k], k] - (lowered - MAX_SINK * c.leg)).max(initial=0.0) < 1e-9 * c.leg
        assert np.abs(c.after[1][free[:, k], foot.ankle] - c.before[1][free[:, k], foot.ankle]).max(initial=0.0) < 1e-9


def test_the_floor_defaults_to_the_clips_own_and_a_floor_that_does_not_fit_is_refused():
    c = samples_result()
    own = lock_feet(c.result, c.contacts, c.feet)
    given = lock_feet(c.result, c.contacts, c.feet, floor=ground_levels(c.result, c.feet))
    assert np.array_equal(own.clip.motion, given.clip.motion)
    low = lock_feet(c.result, c.contacts, c.feet, floor=np.full(2, -1e6))
    assert not low.lift.any()
    with pytest.raises(PcaBlendError, match="floor of shape"):
        lock_feet(c.result, c.contacts, c.feet, floor=np.zeros(3))


# -- what stays ------------------------------------------------------------------------------


def test_frames_outside_the_runs_and_their_eases_keep_their_rotations_exactly():
    c = samples_result("eq12")  # B's legs: no foot in the floor, unless the root comes down
    contacts = np.zeros_like(c.contacts)
    contacts[100:130, 0] = True
    lock = lock_feet(c.result, contacts, c.feet, floor=c.floor, max_root_drop=0.0)
    assert not lock.lift.any()
    touched = contacts.any(axis=1) | lock.ease.any(axis=1)
    rotations = c.result.skeleton.rotation_columns()
    assert np.array_equal(lock.clip.motion[np.ix_(~touched, rotations)], c.result.motion[np.ix_(~touched, rotations)])
    assert not np.array_equal(lock.clip.motion[touched], c.result.motion[touched])


def test_only_the_legs_rotations_and_the_roots_height_change():
    c = samples_result()
    skeleton = c.result.skeleton
    changed = np.flatnonzero(np.any(c.lock.clip.motion != c.result.motion, axis=0))
    labels = skeleton.channel_labels()
    legs = {skeleton.joints[j].name for foot in c.feet for j in (foot.hip, foot.knee, foot.ankle)}
    root = skeleton.joints[0].name
    assert all(labels[i].split(".")[0] in legs and labels[i].endswith("rotation") or labels[i] == f"{root}.Yposition"
               for i in changed)


@pytest.mark.parametrize("source", SOURCES)
def test_the_ease_is_the_few_frames_either_side_of_each_run(source):
    c = case(source, "eq11")
    frames = default_ease_frames(c.result.frame_time)
    assert frames == max(2, round(EASE_SECONDS / c.result.frame_time))
    assert c.lock.ease_frames == frames
    for k in range(len(c.feet)):
        expected = dilate(c.contacts[:, k], frames) & ~c.contacts[:, k]
        assert np.array_equal(c.lock.ease[:, k], expected)


def test_in_a_gap_shorter_than_the_ease_the_leg_goes_from_one_runs_pose_to_the_next():
    c = samples_result("eq12")
    contacts = np.zeros_like(c.contacts)
    contacts[100:120, 0] = contacts[126:150, 0] = True  # a 6-frame gap; the eases are 12 frames
    lock = lock_feet(c.result, contacts, c.feet, floor=c.floor, max_root_drop=0.0)
    knee = c.feet[0].knee
    columns, order = c.result.skeleton.joint_rotation_columns(knee), c.result.skeleton.joints[knee].rotation_order
    raw = euler_to_matrix(c.result.motion[:, columns], order)
    locked = euler_to_matrix(lock.clip.motion[:, columns], order)
    first, last = (np.linalg.inv(raw[f]) @ locked[f] for f in (119, 126))  # the solve's changes at the edges
    # On the gap the change goes from one edge's to the other's with weights summing to 1, so
    # each frame's turn is the blend's own plus at most the smoothstep's steepest step
    # (1.5 / 7 per frame) of the difference of the two changes (rotation vectors).
    spread = 1.5 / 7.0 * np.linalg.norm(log(first) - log(last))
    turn = geodesic_angle(locked[119:126], locked[120:127])
    own = geodesic_angle(raw[119:126], raw[120:127])
    assert np.all(turn <= own + spread + 1e-12)
    assert spread > 0.05  # the two runs do ask for different knees


@pytest.mark.parametrize("source, recipe", EVERY_CASE)
def test_rewritten_angles_stay_on_the_branch_of_the_originals(source, recipe):
    c = case(source, recipe)
    columns = c.result.skeleton.rotation_columns()
    assert np.abs(c.lock.clip.motion[:, columns] - c.result.motion[:, columns]).max() < np.pi


def test_no_contacts_and_no_foot_in_the_floor_leave_the_clip_as_it_was():
    c = samples_result("eq12")
    lock = lock_feet(c.result, np.zeros_like(c.contacts), c.feet, floor=c.floor)
    assert np.array_equal(lock.clip.motion, c.result.motion)
    assert not lock.ease.any() and not lock.root_drop.any() and lock.locked_frames == 0


def test_contacts_and_settings_that_do_not_fit_are_refused():
    c = samples_result()
    with pytest.raises(PcaBlendError, match="contacts of shape"):
        lock_feet(c.result, c.contacts[:-1], c.feet)
    with pytest.raises(PcaBlendError, match="contacts of shape"):
        lock_feet(c.result, c.contacts, c.feet[:1])
    with pytest.raises(PcaBlendError, match="ease frames"):
        lock_feet(c.result, c.contacts, c.feet, ease_frames=-1)
    with pytest.raises(PcaBlendError, match="up axis"):
        lock_feet(c.result, c.contacts, c.feet, up="x")
    with pytest.raises(PcaBlendError, match="root joint"):
        lock_feet(c.result, c.contacts, c.feet, root=99)


# -- other skeletons: up axis, motion root, four feet ---------------------------------------------


def _shifted(foot: Foot, by: int) -> Foot:
    return replace(foot, hip=foot.hip + by, knee=foot.knee + by, ankle=foot.ankle + by,
                   toe=None if foot.toe is None else foot.toe + by)


def under_top_joint(clip: Clip, channels: tuple[str, ...] = (), values=()) -> Clip:
    """``clip`` hung below a new top joint 'World' (offset 0) whose channels hold ``values``
    (radians) on every frame."""
    joints = (Joint("World", -1, np.zeros(3), tuple(channels)),) + tuple(
        replace(joint, parent=joint.parent + 1) for joint in clip.skeleton.joints)
    held = np.broadcast_to(np.asarray(values, dtype=float), (clip.frame_count, len(channels)))
    return Clip(clip.name, Skeleton(joints), clip.frame_time, np.hstack([held, clip.motion]))


Z_UP = euler_to_matrix(np.array([np.pi / 2, 0.0, 0.0]), "XYZ")  # turns +Y onto +Z


def z_up(clip: Clip) -> Clip:
    """``clip`` turned so that its up is +Z: the root's position and rotation turned by Z_UP."""
    skeleton = clip.skeleton
    motion = clip.motion.copy()
    position = [skeleton.channel_columns(0)[skeleton.joints[0].channels.index(axis)]
                for axis in ("Xposition", "Yposition", "Zposition")]
    rotation = skeleton.joint_rotation_columns(0)
    order = skeleton.joints[0].rotation_order
    motion[:, position] = motion[:, position] @ Z_UP.T
    motion[:, rotation] = matrix_to_euler(Z_UP @ euler_to_matrix(motion[:, rotation], order), order)
    return clip.with_motion(motion)


def test_a_z_up_clip_locks_as_its_y_up_twin():
    c = samples_result()
    turned = z_up(c.result)
    floor = ground_levels(z_up(c.base), c.feet, up="z")
    assert np.abs(floor - c.floor).max() < 1e-9
    lock = lock_feet(turned, c.contacts, c.feet, up="z", floor=floor)
    legs = [column for foot in c.feet for joint in (foot.hip, foot.knee, foot.ankle)
            for column in c.result.skeleton.joint_rotation_columns(joint)]
    assert np.abs(lock.clip.motion[:, legs] - c.lock.clip.motion[:, legs]).max() < 1e-9
    assert np.abs(lock.root_drop - c.lock.root_drop).max() < 1e-9 * c.leg
    positions = joint_transforms(lock.clip)[0]
    assert np.abs(positions - c.after[0] @ Z_UP.T).max() < 1e-9 * c.leg
    # The drop goes along Z: the root's Z channel, not its Y channel.
    z = c.result.skeleton.channel_columns(0)[2]
    assert np.abs(lock.clip.motion[:, z] - (turned.motion[:, z] - lock.root_drop)).max() < 1e-9
    assert lock.root_drop.max() > 0.0


def test_a_motion_root_below_a_still_top_joint_carries_the_drop():
    c = samples_result()
    hung = under_top_joint(c.result)
    feet = tuple(_shifted(foot, 1) for foot in c.feet)
    lock = lock_feet(hung, c.contacts, feet, root=1, floor=c.floor)
    assert np.abs(lock.clip.motion - c.lock.clip.motion).max() < 1e-9
    assert lock.root == 1 and not lock.notes
    # The still top joint has no channel to lower: the default root cannot carry the drop.
    top = lock_feet(hung, c.contacts, feet, floor=c.floor)
    assert top.root == 0 and not top.root_drop.any()
    assert top.notes and "'World' has no position channels" in top.notes[0]


def test_a_motion_root_below_a_turned_top_joint_drops_along_world_up():
    c = samples_result()
    hung = under_top_joint(c.result, ("Xrotation",), (np.pi / 2,))  # the top joint turns Y up onto Z
    feet = tuple(_shifted(foot, 1) for foot in c.feet)
    floor = ground_levels(hung, feet, up="z")
    lock = lock_feet(hung, c.contacts, feet, up="z", root=1, floor=floor)
    # In the root's own frame the drop is along its Y channel, exactly as for the clip itself.
    own = lock_feet(c.result, c.contacts, c.feet, floor=ground_levels(c.result, c.feet))
    assert np.abs(lock.clip.motion[:, 1:] - own.clip.motion).max() < 1e-9
    height = joint_transforms(lock.clip)[0][:, 1, 2] - joint_transforms(hung)[0][:, 1, 2]
    assert np.abs(height + lock.root_drop).max() < 1e-9 and lock.root_drop.max() > 0.0


def test_a_root_without_a_channel_along_up_is_not_lowered_and_says_so():
    c = samples_result()
    skeleton = c.result.skeleton
    channels = tuple(ch for ch in skeleton.joints[0].channels if ch != "Yposition")
    columns = [col for col, ch in zip(skeleton.channel_columns(0), skeleton.joints[0].channels) if ch != "Yposition"]
    keep = columns + list(range(len(skeleton.joints[0].channels), skeleton.channel_count))
    flat = Clip("flat", Skeleton((replace(skeleton.joints[0], channels=channels),) + skeleton.joints[1:]),
                c.result.frame_time, c.result.motion[:, keep])
    lock = lock_feet(flat, c.contacts, c.feet, floor=c.floor)
    assert not lock.root_drop.any()
    assert lock.notes and "cannot move it along the up axis" in lock.notes[0]
    # Legs below the root but not below the joint asked to carry the drop: no drop either.
    spine = lock_feet(c.result, c.contacts, c.feet, root=1, floor=c.floor)
    assert not spine.root_drop.any() and "do not hang below the motion root 'Spine'" in spine.notes[0]


def four_legged(clip: Clip, feet, contacts, shift: int, forward: float):
    """``clip`` with a second pair of legs (copies of the first, ``forward`` further along
    +Z, stepping ``shift`` frames later), its four feet and their contacts."""
    skeleton = clip.skeleton
    legs = sorted({j for foot in feet for j in range(len(skeleton.joints))
                   if any(_ancestor_or_self(skeleton, j, foot.hip) for foot in feet)})
    count = len(skeleton.joints)
    index = {old: count + i for i, old in enumerate(legs)}
    added = []
    for old in legs:
        joint = skeleton.joints[old]
        if joint.parent in index:
            added.append(replace(joint, name="Front" + joint.name, parent=index[joint.parent]))
        else:
            added.append(replace(joint, name="Front" + joint.name, offset=joint.offset + np.array([0.0, 0.0, forward])))
    columns = [col for old in legs for col in skeleton.channel_columns(old)]
    motion = np.hstack([clip.motion, np.roll(clip.motion[:, columns], shift, axis=0)])
    front = tuple(replace(foot, hip=index[foot.hip], knee=index[foot.knee], ankle=index[foot.ankle],
                          toe=None if foot.toe is None else index[foot.toe]) for foot in feet)
    quadruped = Clip("four legs", Skeleton(skeleton.joints + tuple(added)), clip.frame_time, motion)
    return quadruped, tuple(feet) + front, np.hstack([contacts, np.roll(contacts, shift, axis=0)])


def _ancestor_or_self(skeleton, joint: int, ancestor: int) -> bool:
    while joint >= 0:
        if joint == ancestor:
            return True
        joint = skeleton.joints[joint].parent
    return False


def test_four_feet_are_each_planted_and_the_root_drops_for_all_of_them():
    c = samples_result()
    quadruped, feet, contacts = four_legged(c.result, c.feet, c.contacts, shift=15, forward=0.8 * c.leg)
    floor = ground_levels(quadruped, feet)
    lock = lock_feet(quadruped, contacts, feet, floor=floor)
    positions = joint_transforms(lock.clip)[0]
    assert lock.targets.shape == (c.result.frame_count, 4, 3) and lock.ease.shape == (c.result.frame_count, 4)
    for k, foot in enumerate(feet):
        reached = contacts[:, k] & ~lock.unreached[:, k]
        assert reached.sum() > 0.5 * contacts[:, k].sum()
        assert np.linalg.norm(positions[reached, foot.ankle] - lock.targets[reached, k], axis=-1).max() < 1e-9 * c.leg
    assert np.all(lock.root_drop >= lock.need) and lock.root_drop.max() > 0.0
    # Without a drop each leg is locked on its own: the hind legs as on the two-legged clip.
    still = lock_feet(quadruped, contacts, feet, floor=floor, max_root_drop=0.0)
    biped = lock_feet(c.result, c.contacts, c.feet, floor=floor[:2], max_root_drop=0.0)
    assert np.abs(still.clip.motion[:, :c.result.skeleton.channel_count] - biped.clip.motion).max() < 1e-9


# -- the figures --------------------------------------------------------------------------------


def test_the_figures_are_the_measures_of_the_clips():
    c = samples_result()
    figures = c.figures()
    a, b = c.inputs
    assert figures["input_knee_speed_max_deg_per_s"] == [knee_angular_speed(clip, c.feet).max() for clip in (a, b)]
    assert figures["knee_speed_max_deg_per_s"] == knee_angular_speed(c.lock.clip, c.feet).max()
    fastest_input = max(figures["input_knee_speed_max_deg_per_s"])
    assert figures["knee_speed_ratio"] == figures["knee_speed_max_deg_per_s"] / fastest_input
    base = figures["base_root_acceleration_p95"]
    assert figures["root_acceleration_ratio"] == figures["root_acceleration_p95"] / base
    assert figures["root_drop_max"] == c.lock.root_drop.max()
    assert figures["root_drop_frames"] == np.count_nonzero(c.lock.root_drop)
    assert 0 < figures["root_drop_need_frames"] == np.count_nonzero(c.lock.need) <= figures["root_drop_frames"]
    assert figures["sink_max_leg_lengths"] == sink_below_floor(c.lock.clip, c.feet, c.floor).max() / c.leg


def test_the_knee_speed_is_the_turn_of_the_knees_local_rotation_per_second():
    c = samples_result()
    foot = c.feet[0]
    columns = c.base.skeleton.joint_rotation_columns(foot.knee)
    local = euler_to_matrix(c.base.motion[:, columns], c.base.skeleton.joints[foot.knee].rotation_order)
    expected = np.degrees(geodesic_angle(local[:-1], local[1:])) / c.base.frame_time
    assert np.abs(knee_angular_speed(c.base, c.feet)[:, 0] - expected).max() < 1e-9


def test_the_root_acceleration_of_a_steady_bob_is_its_amplitude_times_its_frequency_squared():
    c = samples_result()
    frames = np.arange(600)
    frame_time = 1.0 / 120.0
    amplitude, omega = 2.0, 2.0 * np.pi * 1.5
    motion = np.repeat(c.base.motion[:1], len(frames), axis=0)
    motion[:, 1] = 90.0 + amplitude * np.sin(omega * frames * frame_time)
    bob = c.base.with_motion(motion, frame_time=frame_time)
    acceleration = root_vertical_acceleration(bob)
    assert abs(acceleration.max() - amplitude * omega**2) < 1e-3 * amplitude * omega**2



@pytest.mark.parametrize("bob, compared", [(0.0, False), (1e-13, False), (1e-3, True)])
def test_the_acceleration_ratio_needs_a_base_root_that_moves_up_and_down(bob, compared):
    # A base root gliding at one height (to rounding) has no acceleration to compare with: no
    # ratio, rather than the result's bob divided by round-off.
    c = samples_result()
    motion = c.base.motion.copy()
    frames = np.arange(c.base.frame_count)
    motion[:, 1] = 90.0 + bob * np.random.default_rng(7).standard_normal(len(frames))
    glide = c.base.with_motion(motion)
    figures = lock_figures(glide, c.inputs, c.result, c.lock, c.feet)
    assert (figures["base_root_acceleration_p95"] > 0.0) == (bob > 0.0)
    if compared:
        assert figures["root_acceleration_ratio"] == figures["root_acceleration_p95"] / figures["base_root_acceleration_p95"]
    else:
        assert figures["root_acceleration_ratio"] is None

# -- the issue's target ------------------------------------------------------------------------


def skate_figures(c: Case) -> tuple[float, float, float]:
    """(base, raw result, cleaned result) foot skate in leg lengths per second, over the
    base's contacts, the ease frames left out of the cleaned figure."""
    base = foot_skate(c.base, c.contacts, c.feet).leg_lengths_per_second
    raw = foot_skate(c.result, c.contacts, c.feet).leg_lengths_per_second
    cleaned = foot_skate(c.lock.clip, c.contacts, c.feet, exclude=c.lock.ease).leg_lengths_per_second
    return base, raw, cleaned


@pytest.mark.parametrize("source, recipe", HELD_CASES)
def test_foot_skate_after_locking_is_within_the_issues_target(source, recipe):
    c = case(source, recipe)
    base, raw, cleaned = skate_figures(c)
    print(f"{source} {recipe}: base {base:.3f}, raw {raw:.3f}, cleaned {cleaned:.3f} leg lengths/s")
    assert cleaned <= 1.2 * base + 0.02


@pytest.mark.parametrize("source", SOURCES)
def test_locking_lowers_eq9s_foot_skate(source):
    # eq9 is reported, not held to the target: it doubles the inputs' joint angles.
    c = case(source, "eq9")
    base, raw, cleaned = skate_figures(c)
    print(f"{source} eq9: base {base:.3f}, raw {raw:.3f}, cleaned {cleaned:.3f} leg lengths/s "
          f"(target {1.2 * base + 0.02:.3f}, not held)")
    assert cleaned < raw


def test_with_the_base_given_the_feet_stand_where_the_bases_stand():
    """The result walks the base's root path; the footprints that fit it are the base's."""
    a, b = inputs("samples")
    feet = find_feet(b.skeleton)
    contacts = detect_contacts(b, feet)
    result = blend_clips(a, b, BlendSettings(recipe="eq10", foot_lock=False, clamp_deg=None)).clip
    locked = lock_feet(result, contacts, feet, base=b)
    after, own = joint_transforms(locked.clip)[0], joint_transforms(b)[0]
    for k, foot in enumerate(feet):
        reached = contacts[:, k] & ~locked.unreached[:, k] & (locked.lift[:, k] == 0.0)
        assert reached.sum() > 0.5 * contacts[:, k].sum()
        gap = np.linalg.norm(after[reached, foot.ankle] - own[reached, foot.ankle], axis=-1)
        assert gap.max() < 1e-6 * leg_length(b.skeleton, foot)


def test_a_base_of_other_frames_is_refused():
    a, b = inputs("samples")
    feet = find_feet(b.skeleton)
    with pytest.raises(PcaBlendError, match="frames and joints"):
        lock_feet(b, detect_contacts(b, feet), feet, base=b.with_motion(b.motion[:-1]))
