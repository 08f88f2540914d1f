"""Make the two bundled sample walks: walk_a.bvh (bent, shuffling) and walk_b.bvh (brisk).

Run from the repository root:

    python sample_bvh/make_samples.py [--force]

The clips are synthetic and fully deterministic (no random numbers): running this twice
writes byte-identical files. Both use one 20-joint skeleton shaped like the paper's data
(root with 6 channels, every other joint 3 rotation channels, 63 channels in all), Y up,
walking along +Z, centimetres, 60 frames per gait cycle (one right step and one left step),
4 cycles.

How a walk is built. The feet come first: a stance foot is fixed on the ground, rolling
from heel strike (toes up) over the flat foot onto the ball (toes staying flat) until the
toe-off. The root sways, travels and turns with harmonics of the cycle phase; its height is
a sum of two harmonics of the step phase fitted to the height at which the leading stance
knee follows a plain loading curve, lowered if any stance knee would bend less than the
style's minimum. The stance legs reach their ankles by analytic two-bone inverse
kinematics (so no knee hyper-extends and no stance foot sinks or slides). A swing ankle
moves on a cubic from its toe-off position to its next heel strike, matching both speeds,
lifted early in the swing until the toes clear the ground; the spine, neck and arms are sums
of harmonics of the cycle phase.
"""

from __future__ import annotations

import argparse
import sys
from dataclasses import dataclass
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))

from pca_blend.core.rotations.euler import axis_rotation, euler_to_matrix, matrix_to_euler  # noqa: E402
from pca_blend.core.io.bvh import format_bvh, write_bvh  # noqa: E402
from pca_blend.core.motion.clip import Clip, Joint, Skeleton  # noqa: E402
from pca_blend.core.errors import PcaBlendError  # noqa: E402

SAMPLE_DIR = Path(__file__).resolve().parent
FRAMES_PER_CYCLE = 60
CYCLES = 4
FRAME_COUNT = FRAMES_PER_CYCLE * CYCLES

ROOT_CHANNELS = ("Xposition", "Yposition", "Zposition", "Zrotation", "Xrotation", "Yrotation")
ROTATION_CHANNELS = ("Zrotation", "Xrotation", "Yrotation")  # order "ZXY": R = Rz Rx Ry
ORDER = "ZXY"

# Leg and foot geometry (cm). The character faces +Z, so its left is +X.
HIP_OFFSET = np.array([9.0, -4.0, 0.0])  # left hip from the root; the right one mirrors X
THIGH = 46.0
SHANK = 45.0
# Points of the sole in the foot's frame (origin at the ankle): on the ground when flat.
HEEL = np.array([0.0, -8.0, -5.0])
BALL = np.array([0.0, -8.0, 13.0])  # the ToeBase joint
TOE_TIP = np.array([0.0, 0.0, 7.0])  # from the ball: the toe's End Site


def build_skeleton() -> Skeleton:
    """The 20-joint skeleton both samples share (joints depth-first, as the file lists them)."""
    joints: list[Joint] = []

    def add(name: str, parent: str | None, offset, end_site=None) -> None:
        parent_index = -1 if parent is None else [j.name for j in joints].index(parent)
        channels = ROOT_CHANNELS if parent is None else ROTATION_CHANNELS
        site = None if end_site is None else np.array(end_site, dtype=float)
        joints.append(Joint(name, parent_index, np.array(offset, dtype=float), channels, site))

    add("Hips", None, (0.0, 0.0, 0.0))
    # The spine starts 10 cm up so that the root bone Blender makes (towards the mean of
    # its children) does not have zero length.
    add("Spine", "Hips", (0.0, 10.0, 0.0))
    add("Neck", "Spine", (0.0, 42.0, 0.0))
    add("Head", "Neck", (0.0, 10.0, 1.0), end_site=(0.0, 18.0, 0.0))
    for side, sign in (("Left", 1.0), ("Right", -1.0)):
        add(f"{side}Shoulder", "Spine", (sign * 3.0, 39.0, 0.0))
        add(f"{side}Arm", f"{side}Shoulder", (sign * 14.0, 0.0, 0.0))
        add(f"{side}ForeArm", f"{side}Arm", (0.0, -29.0, 0.0))
        add(f"{side}Hand", f"{side}ForeArm", (0.0, -26.0, 0.0), end_site=(0.0, -17.0, 0.0))
    for side, sign in (("Left", 1.0), ("Right", -1.0)):
        add(f"{side}UpLeg", "Hips", HIP_OFFSET * [sign, 1.0, 1.0])
        add(f"{side}Leg", f"{side}UpLeg", (0.0, -THIGH, 0.0))
        add(f"{side}Foot", f"{side}Leg", (0.0, -SHANK, 0.0))
        add(f"{side}ToeBase", f"{side}Foot", BALL, end_site=TOE_TIP)
    return Skeleton(tuple(joints))


@dataclass(frozen=True)
class Style:
    """Everything that makes one walk differ from the other. Angles in degrees, lengths in cm;
    times ``u`` are fractions of the gait cycle after the foot's heel strike."""

    name: str
    frame_time: float
    stride: float  # root travel per cycle (two steps)
    stance_knee: tuple[float, float, float]  # knee at heel strike, loading, mid-stance
    min_knee: float  # no knee is ever straighter than this
    surge: float  # forward speed wobble (slowest at mid-stance)
    sway: float  # sideways root travel towards the stance foot
    pelvis_pitch: float  # forward tilt of the pelvis
    pelvis_yaw: float  # the swing leg's hip comes forward
    pelvis_roll: float  # the swing leg's hip drops
    spine_flexion: float  # forward bend of the spine
    thorax_counter: float  # spine yaw against the pelvis, as a multiple of pelvis_yaw
    neck_flexion: float
    head_flexion: float
    nod: float  # head bob with each step
    shoulder_protraction: float  # shoulders rolled forward
    arm_swing: float
    arm_bias: float  # arms held forward (+) of hanging
    arm_abduction: float
    elbow_flexion: float
    elbow_swing: float  # extra elbow bend as the arm swings forward
    wrist_flexion: float
    foot_width: float  # distance of each foot's line from the walking line
    toe_out: float
    heel_strike_pitch: float  # toes up at heel strike (ankle dorsiflexed)
    toe_off_pitch: float  # toes down at toe-off (push-off)
    foot_flat: float  # u when the foot is flat
    heel_off: float  # u when the heel rises
    toe_off: float  # u when the foot leaves the ground
    ankle_under_root: float  # u when the flat foot's ankle passes under the root
    toe_clearance: float  # of the swing foot above the ground, mid-swing
    swing_dorsiflexion: float  # toes lifted during the swing


# A: depressed, bent forward, arms hanging, short shuffling steps, slow (1.2 s a cycle).
STYLE_A = Style(
    name="walk_a",
    frame_time=0.02,
    stride=70.0,
    stance_knee=(16.0, 24.0, 18.0),
    min_knee=12.0,
    surge=0.3,
    sway=3.0,
    pelvis_pitch=5.0,
    pelvis_yaw=3.0,
    pelvis_roll=2.0,
    spine_flexion=20.0,
    thorax_counter=1.3,
    neck_flexion=12.0,
    head_flexion=6.0,
    nod=1.5,
    shoulder_protraction=12.0,
    arm_swing=4.0,
    arm_bias=0.0,
    arm_abduction=4.0,
    elbow_flexion=10.0,
    elbow_swing=3.0,
    wrist_flexion=8.0,
    foot_width=11.0,
    toe_out=10.0,
    heel_strike_pitch=3.0,
    toe_off_pitch=12.0,
    foot_flat=0.08,
    heel_off=0.48,
    toe_off=0.66,
    ankle_under_root=0.34,
    toe_clearance=1.0,
    swing_dorsiflexion=5.0,
)

# B: brisk, upright, big arm swing with bent elbows, long steps with a clear heel strike.
STYLE_B = Style(
    name="walk_b",
    frame_time=1.0 / 60.0,
    stride=128.0,
    stance_knee=(5.0, 15.0, 12.0),
    min_knee=3.0,
    surge=0.8,
    sway=2.0,
    pelvis_pitch=2.0,
    pelvis_yaw=7.0,
    pelvis_roll=4.0,
    spine_flexion=-1.0,
    thorax_counter=1.8,
    neck_flexion=-2.0,
    head_flexion=0.0,
    nod=0.5,
    shoulder_protraction=-4.0,
    arm_swing=30.0,
    arm_bias=4.0,
    arm_abduction=8.0,
    elbow_flexion=45.0,
    elbow_swing=25.0,
    wrist_flexion=0.0,
    foot_width=8.0,
    toe_out=5.0,
    heel_strike_pitch=25.0,
    toe_off_pitch=38.0,
    foot_flat=0.12,
    heel_off=0.34,
    toe_off=0.60,
    ankle_under_root=0.28,
    toe_clearance=2.0,
    swing_dorsiflexion=8.0,
)

STYLES = (STYLE_A, STYLE_B)


def _ease(s: np.ndarray) -> np.ndarray:
    """0 -> 1 with zero slope at both ends (half a cosine)."""
    s = np.clip(s, 0.0, 1.0)
    return (1.0 - np.cos(np.pi * s)) / 2.0


def _foot_rotation(pitch: np.ndarray, yaw: float) -> np.ndarray:
    """Global foot orientation: turned by ``yaw`` about Y, toes up by ``pitch`` (radians)."""
    return axis_rotation(np.full_like(pitch, yaw), "Y") @ axis_rotation(-pitch, "X")


def _upper_body(style: Style, phase: np.ndarray) -> dict[str, np.ndarray]:
    """Rotation channels (F, 3) in degrees, ZXY order, of the root and everything above it."""
    two = 2.0 * phase  # one period per step
    mid_stance = 2.0 * np.pi * style.ankle_under_root
    yaw = style.pelvis_yaw * np.cos(phase)
    roll = -style.pelvis_roll * np.sin(phase - 2.0 * np.pi * 0.05)
    pitch = style.pelvis_pitch + 0.3 * style.pelvis_yaw * np.cos(two - 2.0 * mid_stance)
    spine_yaw = -style.thorax_counter * yaw
    spine_roll = -0.7 * roll
    spine_pitch = style.spine_flexion + 0.5 * np.cos(two - 2.0 * mid_stance)
    trunk_pitch = pitch + spine_pitch  # the arms hang from this
    zero = np.zeros_like(phase)
    channels = {
        "Hips": (roll, pitch, yaw),
        "Spine": (spine_roll, spine_pitch, spine_yaw),
        # The neck turns the head back to face the walking direction and keeps it level.
        "Neck": (-(roll + spine_roll), style.neck_flexion + zero, -(yaw + spine_yaw)),
        "Head": (zero, style.head_flexion + style.nod * np.cos(two - 2.0 * mid_stance + 0.6), zero),
    }
    for side, sign in (("Left", 1.0), ("Right", -1.0)):
        # The left arm swings forward (negative X) with the right leg: right heel strike at 0.
        forward = sign * np.cos(phase - 0.25)  # arms lag the legs a little
        channels[f"{side}Shoulder"] = (zero + sign * 1.0, zero, -sign * style.shoulder_protraction + zero)
        channels[f"{side}Arm"] = (
            sign * (style.arm_abduction + 0.15 * style.arm_swing * (1.0 - forward)),
            -trunk_pitch - style.arm_bias - style.arm_swing * forward,
            sign * 5.0 + zero,
        )
        channels[f"{side}ForeArm"] = (
            zero,
            -(style.elbow_flexion + style.elbow_swing * forward),
            sign * 10.0 + zero,
        )
        channels[f"{side}Hand"] = (sign * 3.0 + zero, -style.wrist_flexion + 2.0 * forward, zero)
    return {name: np.stack(values, axis=1) for name, values in channels.items()}


def _root_horizontal(style: Style, time: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Root x (sideways sway towards the stance foot) and z (travel, slowest at mid-stance)."""
    phase = 2.0 * np.pi * time
    mid_stance = 2.0 * np.pi * style.ankle_under_root
    x = -style.sway * np.sin(phase - 2.0 * np.pi * 0.05)
    z = style.stride * time - style.surge * np.sin(2.0 * (phase - mid_stance))
    return x, z


def _root_rotation(style: Style, time: np.ndarray) -> np.ndarray:
    """(F, 3, 3) orientation of the pelvis."""
    return euler_to_matrix(np.radians(_upper_body(style, 2.0 * np.pi * time)["Hips"]), ORDER)


def _strike_offset(side: float) -> float:
    """The right heel strikes at whole cycles, the left half a cycle later."""
    return 0.0 if side < 0 else 0.5


def _stance_phase(time: np.ndarray, side: float) -> tuple[np.ndarray, np.ndarray]:
    """Number of the foot's last heel strike, and the time u since then (in cycles)."""
    strike_time = time - _strike_offset(side)
    step = np.floor(strike_time)
    return step, strike_time - step


def _rolling_foot(
    style: Style, u: np.ndarray, step: np.ndarray, side: float
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Stance (0 <= u <= toe_off) after heel strike number ``step``: pivot on the heel, stand
    flat, pivot on the ball with the toes flat. Ankle position (F, 3), foot pitch (F,)
    in radians (toes up), toe flexion (F,)."""
    yaw = side * np.radians(style.toe_out)
    on_heel = u < style.foot_flat
    rolling = np.clip((u - style.heel_off) / (style.toe_off - style.heel_off), 0.0, 1.0)
    pitch = np.where(
        on_heel,
        np.radians(style.heel_strike_pitch) * (1.0 - _ease(u / style.foot_flat)),
        # Rolling onto the ball speeds up until the toe-off, so the foot leaves the ground moving.
        -np.radians(style.toe_off_pitch) * (1.0 - np.cos(np.pi / 2.0 * rolling)),
    )
    # The flat foot's ankle passes under the (mean) root at u = ankle_under_root.
    heel_z = style.stride * (step + _strike_offset(side) + style.ankle_under_root) + HEEL[2]
    heel = np.stack([np.full_like(heel_z, side * style.foot_width), np.zeros_like(heel_z), heel_z], axis=-1)
    ball = heel + _foot_rotation(np.zeros_like(pitch), yaw) @ (BALL - HEEL)
    pivot = np.where(on_heel[:, None], heel, ball)
    pivot_local = np.where(on_heel[:, None], HEEL, BALL)
    ankle = pivot - np.einsum("fij,fj->fi", _foot_rotation(pitch, yaw), pivot_local)
    toe = np.where(on_heel, 0.0, pitch)  # the toes stay on the ground while the heel rises
    return ankle, pitch, toe


def _leg_reach(knee: np.ndarray) -> np.ndarray:
    """Hip-to-ankle distance with the knee bent by ``knee`` (radians)."""
    return np.sqrt(THIGH**2 + SHANK**2 + 2.0 * THIGH * SHANK * np.cos(knee))


def _knee_target(style: Style, u: np.ndarray) -> np.ndarray:
    """Knee flexion (radians) wanted in the first half of stance: straight at heel strike,
    bending to absorb the load, straightening again at mid-stance."""
    knots = (0.0, 0.12, 0.35, 0.5)
    strike, loading, middle = style.stance_knee
    return np.radians(np.interp(u, knots, (strike, loading, middle, middle + 2.0)))


def _hip_offsets(style: Style, time: np.ndarray, side: float) -> np.ndarray:
    """(F, 3) hip joint from the root position, in global axes."""
    return np.einsum("fij,j->fi", _root_rotation(style, time), HIP_OFFSET * [side, 1.0, 1.0])


def _highest_root(
    style: Style, time: np.ndarray, side: float, knee: np.ndarray, ankle: np.ndarray
) -> np.ndarray:
    """Root height at which this side's leg reaches ``ankle`` with the knee bent by ``knee``."""
    x, z = _root_horizontal(style, time)
    hip = _hip_offsets(style, time, side) + np.stack([x, np.zeros_like(x), z], axis=1)
    horizontal = (hip[:, 0] - ankle[:, 0]) ** 2 + (hip[:, 2] - ankle[:, 2]) ** 2
    return ankle[:, 1] - hip[:, 1] + np.sqrt(_leg_reach(knee) ** 2 - horizontal)


def _stance_ankle(style: Style, time: np.ndarray, side: float) -> np.ndarray:
    """(F, 3) ankle of the rolling stance foot (u clipped to the toe-off)."""
    step, u = _stance_phase(time, side)
    return _rolling_foot(style, np.minimum(u, style.toe_off), step, side)[0]


HEIGHT_HARMONICS = 2  # of the step frequency (two steps a cycle): a gentle bounce
HAND_OVER = 0.12  # cycles before a heel strike in which the root settles to the landing height


def _height_curve(style: Style) -> np.ndarray:
    """Coefficients of the root height, a sum of harmonics of the step phase.

    Fitted to the height the leading leg wants (``_knee_target``), handing over before each
    heel strike to the height at which the other leg will land, then lowered as a whole if
    some stance knee would bend less than ``min_knee``.
    """
    time = np.arange(FRAMES_PER_CYCLE) / FRAMES_PER_CYCLE
    wanted = np.empty_like(time)
    for side in (-1.0, 1.0):
        step, u = _stance_phase(time, side)
        leading = u < 0.5
        here = _highest_root(style, time, side, _knee_target(style, u), _stance_ankle(style, time, side))
        # The other foot lands at the next half cycle: its heel-strike ankle and knee.
        landing_ankle = _rolling_foot(style, np.zeros_like(u), step + (1.0 if side > 0 else 0.0), -side)[0]
        with np.errstate(invalid="ignore"):  # out of reach long before the landing: unused
            landing = _highest_root(style, time, -side, _knee_target(style, np.zeros_like(u)), landing_ankle)
        hand_over = _ease((u - (0.5 - HAND_OVER)) / HAND_OVER)
        settling = leading & (hand_over > 0.0)
        here[settling] += (landing - here)[settling] * hand_over[settling]
        wanted[leading] = here[leading]
    basis = _height_basis(time)
    coefficients = np.linalg.lstsq(basis, wanted, rcond=None)[0]
    height = basis @ coefficients
    highest_allowed = np.full_like(time, np.inf)
    for side in (-1.0, 1.0):
        _, u = _stance_phase(time, side)
        stance = u < style.toe_off
        straight = np.full_like(time, np.radians(style.min_knee))
        limit = _highest_root(style, time, side, straight, _stance_ankle(style, time, side))
        highest_allowed[stance] = np.minimum(highest_allowed[stance], limit[stance])
    coefficients[0] -= max(0.0, float(np.max(height - highest_allowed)))
    return coefficients


def _height_basis(time: np.ndarray) -> np.ndarray:
    step_phase = 4.0 * np.pi * time
    columns = [np.ones_like(time)]
    for harmonic in range(1, HEIGHT_HARMONICS + 1):
        columns += [np.cos(harmonic * step_phase), np.sin(harmonic * step_phase)]
    return np.stack(columns, axis=1)


def _root_path(style: Style, time: np.ndarray, height: np.ndarray) -> np.ndarray:
    """(F, 3) root position; ``height`` are the coefficients from ``_height_curve``."""
    x, z = _root_horizontal(style, time)
    return np.stack([x, _height_basis(time) @ height, z], axis=1)


def _leg_ik(
    hip: np.ndarray, root_rotation: np.ndarray, ankle: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Hip channels (F, 3) in ZXY order (no twist) and knee flexion (F,) reaching ``ankle``.

    The thigh and shank hang along -Y at rest; the knee bends about X (positive: foot back).
    """
    target = np.einsum("fji,fj->fi", root_rotation, ankle - hip)  # into the pelvis frame
    reach = np.linalg.norm(target, axis=1)
    cos_knee = (reach**2 - THIGH**2 - SHANK**2) / (2.0 * THIGH * SHANK)
    knee = np.arccos(np.clip(cos_knee, -1.0, 1.0))
    # Rz(a) Rx(b) v = target, with v the bent leg in the hip frame.
    leg_y = -THIGH - SHANK * np.cos(knee)
    leg_z = -SHANK * np.sin(knee)
    vertical = -np.hypot(target[:, 0], target[:, 1])
    abduction = np.arctan2(target[:, 0], -target[:, 1])
    flexion = np.arctan2(target[:, 2], vertical) - np.arctan2(leg_z, leg_y)
    flexion = np.angle(np.exp(1j * flexion))  # both atan2 are near +-pi: wrap the difference
    return np.stack([abduction, flexion, np.zeros_like(knee)], axis=1), knee


def _stance_joints(style: Style, time: np.ndarray, side: float, height: np.ndarray) -> np.ndarray:
    """(F, 8) leg channels in radians with the foot on the ground (u clipped to the toe-off):
    hip Z X Y, knee X, ankle Z X Y, toe X. Inverse kinematics from the pelvis to the ankle."""
    step, u = _stance_phase(time, side)
    ankle, pitch, toe = _rolling_foot(style, np.minimum(u, style.toe_off), step, side)
    root = _root_path(style, time, height)
    root_rotation = _root_rotation(style, time)
    hip_channels, knee = _leg_ik(root + _hip_offsets(style, time, side), root_rotation, ankle)
    shank = root_rotation @ euler_to_matrix(hip_channels, ORDER) @ axis_rotation(knee, "X")
    foot = _foot_rotation(pitch, side * np.radians(style.toe_out))
    ankle_channels = matrix_to_euler(np.swapaxes(shank, 1, 2) @ foot, ORDER)
    return np.column_stack([hip_channels, knee, ankle_channels, toe])


def _hermite(start, start_slope, end, end_slope, s: np.ndarray) -> np.ndarray:
    """Cubic from ``start`` to ``end`` over s in [0, 1] with the given slopes (per unit s)."""
    s = s[:, None]
    return (
        (2 * s**3 - 3 * s**2 + 1) * start
        + (s**3 - 2 * s**2 + s) * start_slope
        + (-2 * s**3 + 3 * s**2) * end
        + (s**3 - s**2) * end_slope
    )


KNEE, TOE = 3, 7  # columns of _stance_joints
SOFT_KNEE = 7.0  # degrees above min_knee where a swing leg starts to resist straightening


def _soft_reach(reach: np.ndarray, easy: float, longest: float) -> np.ndarray:
    """Factor that shortens reaches beyond ``easy`` smoothly so none exceeds ``longest``."""
    span = longest - easy
    limited = easy + span * np.tanh((reach - easy) / span)
    return np.where(reach > easy, limited / reach, 1.0)


LIFT_PEAK = 0.3  # of the swing: the heel is highest early, as the knee bends most


def _sole_heights(foot: np.ndarray, ankle: np.ndarray, toe: np.ndarray) -> np.ndarray:
    """(F,) height of the lowest of heel, ball and toe tip of a foot (orientation ``foot``)."""
    ball = ankle + foot @ BALL
    points = [ankle + foot @ HEEL, ball, ball + (foot @ axis_rotation(toe, "X")) @ TOE_TIP]
    return np.min(np.stack([point[:, 1] for point in points], axis=1), axis=1)


def _leg_joints(style: Style, time: np.ndarray, side: float, height: np.ndarray) -> np.ndarray:
    """(F, 8) leg channels in radians (see ``_stance_joints``) over a whole walk.

    In the swing the ankle moves from its toe-off position to its next heel-strike position
    along a cubic matching both speeds, lifted early in the swing by as much as the toes need
    to clear the ground by ``toe_clearance``; the leg reaches it by inverse kinematics and is
    never straighter than ``min_knee`` (late in the swing the foot then lags its path). The
    ankle and toe joints move along cubics between the two poses.
    """
    joints = _stance_joints(style, time, side, height)
    step, u = _stance_phase(time, side)
    swing = u >= style.toe_off
    if not swing.any():
        return joints
    time, step, u = time[swing], step[swing], u[swing]
    s = (u - style.toe_off) / (1.0 - style.toe_off)
    duration = 1.0 - style.toe_off  # cycles
    lift_off = step + _strike_offset(side) + style.toe_off
    strike = step + 1.0 + _strike_offset(side)
    delta = 1e-4  # cycles, for the speeds at both ends (one-sided: the stance side)

    def pose_and_speed(at: np.ndarray, towards: float) -> tuple[np.ndarray, np.ndarray]:
        here = _stance_joints(style, at, side, height)
        there = _stance_joints(style, at + towards * delta, side, height)
        return here, (there - here) / (towards * delta) * duration

    def pitch_and_speed(at: np.ndarray, towards: float) -> tuple[np.ndarray, np.ndarray]:
        step_at, u_at = _stance_phase(at, side)
        here = _rolling_foot(style, np.minimum(u_at, style.toe_off), step_at, side)[1]
        step_to, u_to = _stance_phase(at + towards * delta, side)
        there = _rolling_foot(style, np.minimum(u_to, style.toe_off), step_to, side)[1]
        return here[:, None], ((there - here) / (towards * delta) * duration)[:, None]

    def ankle_and_speed(at: np.ndarray, towards: float) -> tuple[np.ndarray, np.ndarray]:
        here = _stance_ankle(style, at, side)
        there = _stance_ankle(style, at + towards * delta, side)
        return here, (there - here) / (towards * delta) * duration

    start, start_slope = pose_and_speed(lift_off, -1.0)
    pitch = _hermite(*pitch_and_speed(lift_off, -1.0), *pitch_and_speed(strike, 1.0), s)[:, 0]
    pitch += np.radians(style.swing_dorsiflexion) * np.sin(np.pi * s) ** 2
    foot = _foot_rotation(pitch, side * np.radians(style.toe_out))
    # The toes relax after push-off, starting at the speed they had.
    relaxing = np.clip(s / 0.4, 0.0, 1.0)
    toe = _hermite(start[:, TOE:], start_slope[:, TOE:] * 0.4, 0.0, 0.0, relaxing)[:, 0]
    path = _hermite(*ankle_and_speed(lift_off, -1.0), *ankle_and_speed(strike, 1.0), s)
    lift_shape = np.sin(np.pi * s ** (np.log(0.5) / np.log(LIFT_PEAK))) ** 2  # 0 -> 1 -> 0
    wanted_clearance = style.toe_clearance * np.sin(np.pi * s) ** 2
    lifting = lift_shape > 0.2  # near toe-off and heel strike the end poses decide
    root = _root_path(style, time, height)
    root_rotation = _root_rotation(style, time)
    hip = root + _hip_offsets(style, time, side)
    longest = _leg_reach(np.radians(style.min_knee))
    easy = _leg_reach(np.radians(style.min_knee + SOFT_KNEE))
    lift = 0.0
    for _ in range(50):  # raise the lift until the sole clears the ground (a few rounds)
        ankle = path + np.outer(lift * lift_shape, [0.0, 1.0, 0.0])
        ankle = hip + (ankle - hip) * _soft_reach(np.linalg.norm(ankle - hip, axis=1), easy, longest)[:, None]
        hip_channels, knee = _leg_ik(hip, root_rotation, ankle)
        shank = root_rotation @ euler_to_matrix(hip_channels, ORDER) @ axis_rotation(knee, "X")
        ankle_channels = matrix_to_euler(np.swapaxes(shank, 1, 2) @ foot, ORDER)
        shortfall = np.where(lifting, wanted_clearance - _sole_heights(foot, ankle, toe), -np.inf)
        worst = int(np.argmax(shortfall / lift_shape))
        if shortfall[worst] <= 0.01:
            break
        lift += shortfall[worst] / lift_shape[worst]
    joints[swing] = np.column_stack([hip_channels, knee, ankle_channels, toe])
    return joints


def _motion(style: Style, skeleton: Skeleton) -> np.ndarray:
    """Channel values (F, 63): root position in cm, rotations in degrees."""
    time = np.arange(FRAME_COUNT) / FRAMES_PER_CYCLE
    degrees = _upper_body(style, 2.0 * np.pi * time)
    height = _height_curve(style)
    for side, sign in (("Left", 1.0), ("Right", -1.0)):
        joints = np.degrees(_leg_joints(style, time, sign, height))
        zero = np.zeros_like(time)
        degrees[f"{side}UpLeg"] = joints[:, 0:3]
        degrees[f"{side}Leg"] = np.column_stack([zero, joints[:, KNEE], zero])
        degrees[f"{side}Foot"] = joints[:, 4:7]
        degrees[f"{side}ToeBase"] = np.column_stack([zero, joints[:, TOE], zero])
    root = _root_path(style, time, height)
    return np.concatenate([root] + [degrees[joint.name] for joint in skeleton.joints], axis=1)


def make_clip(style: Style) -> Clip:
    """The sample walk of one style. Values are rounded (positions to 1e-4 cm, angles to
    1e-4 degrees) so the files stay short and the same on every platform."""
    skeleton = build_skeleton()
    motion = np.round(_motion(style, skeleton), 4) + 0.0  # + 0.0 turns -0.0 into 0.0
    rotations = skeleton.rotation_columns()
    motion[:, rotations] = np.radians(motion[:, rotations])
    return Clip(style.name, skeleton, style.frame_time, motion, source=f"{style.name}.bvh")


def sample_texts() -> dict[str, str]:
    """File name -> BVH text of every sample, as this script writes them."""
    return {f"{style.name}.bvh": format_bvh(make_clip(style)) for style in STYLES}


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--force", action="store_true", help="overwrite existing files")
    arguments = parser.parse_args(argv)
    try:
        for style in STYLES:
            path = SAMPLE_DIR / f"{style.name}.bvh"
            write_bvh(make_clip(style), path, force=arguments.force)
            print(f"wrote {path}")
    except PcaBlendError as error:
        print(f"make_samples: {error}", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    sys.exit(main())
