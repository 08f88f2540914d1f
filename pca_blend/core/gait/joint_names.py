"""What joint names say: the side of the body, and bones split into numbered segments.

Names are split into words at separators, case changes and digits, after any namespace
(``mixamorig:``, ``Armature|``): ``CC_Base_L_Thigh`` -> CC Base L Thigh, ``LHipJoint`` -> L
Hip Joint, ``Bip01 L Calf`` -> Bip 01 L Calf, ``lShldr`` -> l Shldr. A side is a word
``left``/``right``/``l``/``r`` (``LeftUpLeg``, ``thigh_l``, ``DEF-foot.L``, ``FootLeft``),
or a leading l or r glued to a body-part word as CMU's ASF names have it (``lfemur``,
``rtibia``, ``lhand``) and the words left or right glued to one (``leftfoot``), never to
another word (``lowerback``, ``root``).
"""

from __future__ import annotations

import re

from ..motion.clip import Skeleton

_SIDE_WORDS = {"l": "left", "left": "left", "r": "right", "right": "right"}
# Body parts that follow a glued side letter in CMU ASF and similar names.
_GLUED_PARTS = (
    "hipjoint", "femur", "tibia", "foot", "toes", "toe", "clavicle", "humerus", "radius",
    "wrist", "hand", "fingers", "thumb", "hip", "knee", "ankle", "shoulder", "elbow", "thigh",
    "shin", "calf", "leg", "upleg", "arm", "forearm", "upperarm", "collar", "heel", "ball",
    "toebase", "lowerleg", "upperleg",
)
# What the rest of a name (``side_and_part``) says a joint of the leg is.
_LEG_PARTS = {
    "ankle": ("foot", "ankle"),
    "toe": ("toe", "toes", "toebase", "ball"),
    "knee": ("leg", "knee", "tibia", "shin", "calf", "lowerleg", "shank"),
    "hip": ("upleg", "upperleg", "hip", "femur", "thigh"),
}
_WORD = re.compile(r"[A-Z]+(?![a-z])|[A-Z]?[a-z]+|[0-9]+")
_NUMBERED = re.compile(r"(.+?)[ ._\-][0-9]+")


def name_words(name: str) -> list[str]:
    """The words of a joint name, lower case, namespace dropped."""
    name = re.split(r"[:|]", name)[-1]
    return [word.lower() for word in _WORD.findall(name)]


def _word_side(word: str, first: bool) -> str | None:
    if word in _SIDE_WORDS:
        return _SIDE_WORDS[word]
    for side in ("left", "right"):  # 'leftfoot', 'footleft': glued to a body part
        if word.startswith(side) and word[len(side):] in _GLUED_PARTS:
            return side
        if word.endswith(side) and word[:-len(side)] in _GLUED_PARTS:
            return side
    if first and word[:1] in ("l", "r") and word[1:] in _GLUED_PARTS:
        return _SIDE_WORDS[word[:1]]
    return None


def side_of(name: str) -> str | None:
    """'left', 'right' or None (no side, or both) from a joint name."""
    words = name_words(name)
    sides = {_word_side(word, k == 0) for k, word in enumerate(words)} - {None}
    return sides.pop() if len(sides) == 1 else None


def side_and_part(name: str) -> tuple[str | None, str]:
    """(side, the rest of the name): 'LeftUpLeg' -> ('left', 'upleg'), 'rfoot' ->
    ('right', 'foot'), 'foot_l' -> ('left', 'foot'), 'Hips' -> (None, 'hips').

    The rest is the words after the side word, or before it when none but numbers follow,
    joined in lower case.
    """
    words = name_words(name)
    for k, word in enumerate(words):
        side = _word_side(word, k == 0)
        if side is None:
            continue
        if word not in _SIDE_WORDS:  # a glued or compound side: keep the part it carries
            rest = word[1:] if word[:1] in ("l", "r") and word[1:] in _GLUED_PARTS else word.replace(side, "", 1)
            return side, rest + "".join(words[k + 1:])
        after, before = words[k + 1:], words[:k]
        return side, "".join(after if any(not w.isdigit() for w in after) else before)
    return None, "".join(words)


def leg_part(name: str) -> tuple[str | None, str | None]:
    """(side, 'hip' | 'knee' | 'ankle' | 'toe' | None) as a joint's name says:
    'LeftUpLeg' -> ('left', 'hip'), 'CC_Base_R_Foot' -> ('right', 'ankle'); twist and helper
    bones say nothing ('thigh_twist_01_l' -> ('left', None))."""
    side, part = side_and_part(name)
    return side, next((kind for kind, words in _LEG_PARTS.items() if part in words), None)


def continues_parent(skeleton: Skeleton, index: int) -> bool:
    """Whether a joint is a further segment of its parent's bone, named as Blender and
    Rigify number split bones: ``DEF-thigh.L.001`` (and ``.002`` below it) under
    ``DEF-thigh.L``.

    A split bone is one chain: each segment the only joint of that name under the one
    before. Where a joint has several children of that name, the numbers are Blender's
    for new bones of one name (``Bone``, ``Bone.001``, ... over a whole rig), not segments."""
    match = _NUMBERED.fullmatch(skeleton.joints[index].name)
    if match is None:
        return False
    base = match.group(1)

    def of_base(joint: int) -> bool:
        name = skeleton.joints[joint].name
        numbered = _NUMBERED.fullmatch(name)
        return name == base or (numbered is not None and numbered.group(1) == base)

    parent = skeleton.joints[index].parent
    while parent >= 0:
        if sum(of_base(child) for child in skeleton.children_of(parent)) > 1:
            return False  # a branching of that name: bones named alike, not one bone's segments
        name = skeleton.joints[parent].name
        if name == base:
            return True
        if not of_base(parent):
            return False
        parent = skeleton.joints[parent].parent
    return False
