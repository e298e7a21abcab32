"""Which humanoid profile joint an artist's or a motion file's joint name means.

One table serves every naming scheme volskel meets: its own profile (Unity's / Godot's
``LeftUpperArm``), Mixamo's (``mixamorig:LeftForeArm``, ``LeftUpLeg``, ``LeftToeBase``), the
common BVH ones (CMU's ``LowerBack``, ``LeftHip``/``LeftKnee``/``LeftAnkle``, Poser's
``lShldr``/``lThigh``/``lShin``), 3ds Max's biped (0 A.D.'s ``bip01_l_calf``), Blender's
``thigh.L``/``forearm_l`` and the second artist set's ``arm.upper.L``. A name is reduced to its side and its
part word; the part's table says the profile joint. Fingers are read by how each scheme numbers
them (Mixamo's ``LeftHandIndex1``, MakeHuman's ``finger2-1.L``, the biped's ``Finger12``, ...).
Used to retarget motions (source and target alike) and to score where volskel puts the profile
against the artists' own joints.
"""

from __future__ import annotations

import re

from .naming import FINGERS, HUMANOID_BONES, HUMANOID_ENDS, HUMANOID_FINGERS, PHALANGES

PROFILE = HUMANOID_BONES + HUMANOID_ENDS
#: every name :func:`profile_role` may answer: the body, its end markers and the fingers
ROLES = PROFILE + HUMANOID_FINGERS

#: part word (lower case, no separators) → profile joint without its side; sided parts get
#: ``Left``/``Right`` in front. A part not listed means no profile joint (a twist bone), or a
#: finger (:func:`_finger_role`).
_CENTRE = {
    "hips": "Hips", "hip": "Hips", "pelvis": "Hips",
    "spine": "Spine", "abdomen": "Spine", "spine0": "Spine", "spine01": "Spine", "lowerback": "Spine",
    "spine1": "Chest", "chest": "Chest", "spine02": "Chest", "upperback": "Chest", "torso": "Chest",
    "spine2": "UpperChest", "chest2": "UpperChest", "upperchest": "UpperChest", "spine03": "UpperChest",
    "thorax": "UpperChest",
    "neck": "Neck", "lowerneck": "Neck", "neck01": "Neck",
    "head": "Head",
    "headend": "Head_end", "headtopend": "Head_end", "headtop": "Head_end", "headnub": "Head_end",
    "headsite": "Head_end",
}
_SIDED = {
    "shoulder": "Shoulder", "clavicle": "Shoulder", "collar": "Shoulder", "collarbone": "Shoulder",
    "arm": "UpperArm", "upperarm": "UpperArm", "uparm": "UpperArm", "armupper": "UpperArm", "humerus": "UpperArm",
    "shldr": "UpperArm", "upperarm01": "UpperArm",
    "forearm": "LowerArm", "lowerarm": "LowerArm", "loarm": "LowerArm", "armlower": "LowerArm", "elbow": "LowerArm",
    "radius": "LowerArm", "lowerarm01": "LowerArm",
    "hand": "Hand", "wrist": "Hand", "armhand": "Hand",
    "handend": "Hand_end", "handnub": "Hand_end", "handtip": "Hand_end",
    "upleg": "UpperLeg", "thigh": "UpperLeg", "upperleg": "UpperLeg", "legupper": "UpperLeg", "femur": "UpperLeg",
    "hip": "UpperLeg", "upperleg01": "UpperLeg",
    "leg": "LowerLeg", "lowerleg": "LowerLeg", "loleg": "LowerLeg", "leglower": "LowerLeg", "calf": "LowerLeg",
    "shin": "LowerLeg", "knee": "LowerLeg", "tibia": "LowerLeg", "lowerleg01": "LowerLeg",
    "foot": "Foot", "ankle": "Foot",
    "toebase": "Toes", "toe": "Toes", "toes": "Toes", "toe0": "Toes", "ball": "Toes",
    # OpenClonk's Clonk: foot_ball is its ankle (under the knee, at the ground), foot_tip its toes
    "football": "Foot", "foottip": "Toes", "foottipend": "Toes_end",
    "toeend": "Toes_end", "toebaseend": "Toes_end", "toesend": "Toes_end", "toe0nub": "Toes_end",
    "toenub": "Toes_end", "toetip": "Toes_end",
}
#: namespace and rig prefixes that carry no meaning: ``mixamorig:``, ``Armature|``, ``bip01_``, ``DEF-``,
#: OpenClonk's ``skeleton_``
_PREFIX = re.compile(r"^(?:.*[:|])?(?:mixamorig\d*[_:]?|bip0*1[_ ]?|biped[_ ]?|def[-_.]|org[-_.]|armature[_.]|"
                     r"skeleton_)?",
                     re.IGNORECASE)
_SIDE_WORDS = (("left", "Left"), ("right", "Right"))


def _words(name: str) -> list[str]:
    """The lower-case words of a joint name past its prefix, split at separators and camel case."""
    core = _PREFIX.sub("", name, count=1)
    return [w.lower() for w in re.split(r"[\s_.\-]+|(?<=[a-z0-9])(?=[A-Z])", core) if w]


def _side_and_part(words: list[str]) -> tuple[str, str]:
    """("Left"/"Right"/"", the part word in lower case without separators) of a joint name's
    :func:`_words`."""
    low = list(words)
    side = ""
    for word, said in _SIDE_WORDS:
        if word in low:
            side = said
            low.remove(word)
            break
        if low and low[0].startswith(word):  # "leftarm" written as one word
            side, low[0] = said, low[0][len(word):]
            break
    if not side and low:
        if low[0] in ("l", "r") and len(low) > 1:  # l_thigh, L Forearm, lShldr
            side, low = ("Left" if low[0] == "l" else "Right"), low[1:]
        elif low[-1] in ("l", "r") and len(low) > 1:  # thigh.L, forearm_r
            side, low = ("Left" if low[-1] == "l" else "Right"), low[:-1]
        else:  # Blender's duplicates and tips: Thumb.L.001, Thumb.R.002_end
            at = next((k for k in range(len(low) - 1, 0, -1) if low[k] in ("l", "r")), None)
            if at is not None and all(re.fullmatch(r"\d{3}|end", w) for w in low[at + 1:]):
                side, low = ("Left" if low[at] == "l" else "Right"), low[:at] + low[at + 1:]
    return side, "".join(low)


_FINGER_WORDS = {"thumb": "Thumb", "index": "Index", "middle": "Middle", "ring": "Ring", "pinky": "Little",
                 "little": "Little"}
#: a finger joint as the schemes number them, matched on the words joined by "_" (side words
#: still in): MakeHuman's ``finger2-1.L`` (finger 1 the thumb); 3ds Max biped's ``Finger1``,
#: ``Finger12``, ``Finger1Nub`` (finger 0 the thumb; the second digit counts from 0);
#: Mixamo's ``LeftHandIndex1`` … ``4`` (4: the tip), Unreal's ``index_01_l``, Rigify's
#: ``f_index.01.L``, Blender's duplicates ``Index.L``, ``Index.L.001`` (three digits count from
#: 0 after the unnumbered first); Unity's ``Left Index Proximal``
_MAKEHUMAN = re.compile(r"(?:^|_)finger([1-5])_([1-3])(?:_|$)")
_BIPED = re.compile(r"(?:^|_)finger([0-4])(\d?)(_?nub)?(?:_|$)")
_NUMBERED = re.compile(r"(?:^|_)(?:hand_?)?(thumb|index|middle|ring|pinky|little)(?:_[lr])?(?:_?(\d{1,3}))?"
                       r"(?:_[lr])?(_end|_nub|_tip)?(?:_|$)")
#: OpenClonk's Clonk: ``skeleton_hand_digit1.L`` its thumb, ``skeleton_hand_small1.L`` its little finger
_CLONK = re.compile(r"(?:^|_)hand_(digit|small)([1-3])(?:_|$)")
_CLONK_FINGERS = {"digit": "Thumb", "small": "Little"}
_WORDED = re.compile(r"(?:^|_)(thumb|index|middle|ring|pinky|little)_(metacarpal|proximal|intermediate|distal)(?:_|$)")


def _finger_role(words: list[str], side: str) -> str | None:
    """The profile finger joint (:data:`~volskel.skeleton.naming.HUMANOID_FINGERS`) a name's
    :func:`_words` mean on ``side``, or None (a finger of a scheme that does not say which one: CMU's
    ``LThumb``, 0 A.D.'s mitten ``finger_L``)."""
    joined = "_".join(words)
    if "hand_finger" in joined:  # CMU's LeftHandFinger1: one chain for four fingers
        return None
    if m := _MAKEHUMAN.search(joined):
        finger, n, end = FINGERS[int(m[1]) - 1], int(m[2]), False
    elif m := _BIPED.search(joined):
        finger, n, end = FINGERS[int(m[1])], int(m[2] or 0) + 1, bool(m[3])
    elif m := _CLONK.search(joined):
        finger, n, end = _CLONK_FINGERS[m[1]], int(m[2]), False
    elif m := _WORDED.search(joined):
        finger = _FINGER_WORDS[m[1]]
        phalanx = m[2].capitalize()
        return f"{side}{finger}{phalanx}" if phalanx in PHALANGES[finger] else None
    elif m := _NUMBERED.search(joined):
        finger, digits, end = _FINGER_WORDS[m[1]], m[2], bool(m[3])
        n = 1 if digits is None else int(digits) + 1 if len(digits) == 3 else int(digits)
    else:
        return None
    if end or n == 4:
        return f"{side}{finger}_end"
    return f"{side}{finger}{PHALANGES[finger][n - 1]}" if 1 <= n <= 3 else None


def profile_role(name: str) -> str | None:
    """The profile joint (:data:`ROLES`) ``name`` means, or None: ``mixamorig:LeftForeArm`` →
    ``LeftLowerArm``, ``bip01_l_calf`` → ``LeftLowerLeg``, ``thigh.R`` → ``RightUpperLeg``,
    ``HeadTop_End`` → ``Head_end``, ``LeftHandIndex1`` → ``LeftIndexProximal``."""
    if name in ROLES:
        return name
    words = _words(name)
    side, part = _side_and_part(words)
    if side:
        role = _SIDED.get(part)
        return side + role if role else _finger_role(words, side)
    return _CENTRE.get(part)


#: names only the profile itself uses (Mixamo says ``LeftArm``, ``LeftUpLeg``): a rig with one
#: is named by the profile (volskel's own rigs), and its other names are generic, not aliases
#: (volskel's ``spine_2`` is no Mixamo ``Spine2``)
PROFILE_ONLY = ("LeftUpperArm", "RightUpperArm", "LeftUpperLeg", "RightUpperLeg")


SPINE = ("Spine", "Chest", "UpperChest")
#: what makes a rig a humanoid: both arms and both legs named, upper and lower parts
LIMBS = tuple(f"{s}{p}" for s in ("Left", "Right") for p in ("UpperArm", "LowerArm", "UpperLeg", "LowerLeg"))


def names_a_humanoid(roles: dict[str, int]) -> bool:
    """Whether :func:`profile_joints`' ``roles`` name every one of :data:`LIMBS`."""
    return all(r in roles for r in LIMBS)


def profile_joints(names: list[str], parents=None) -> dict[str, int]:
    """{profile joint: index into ``names``} for the names that mean one. Where two names mean the
    same joint, one spelled exactly as the profile wins, else the first; except along the spine,
    where schemes disagree (Mixamo's ``Spine1`` is a chest, 0 A.D.'s ``spine, spine1, chest`` are
    three joints, MakeHuman counts ``spine05`` at the hips up to ``spine01``): with the tree's
    ``parents`` ((J,) array), spine joints whose names collide or run down the tree are ordered
    from the hips up and given Spine, Chest, UpperChest in turn. (MakeHuman's ``upperarm01`` and
    ``upperleg01`` are the long bones, ``...02`` their twist halves.)"""
    exact = any(n in PROFILE_ONLY for n in names)
    roles = [(n if n in ROLES else None) if exact else profile_role(n) for n in names]
    found: dict[str, int] = {}
    for i, (n, role) in enumerate(zip(names, roles)):
        if role is None:
            continue
        if role not in found or (n == role and names[found[role]] != role):
            found[role] = i
    spine = [i for i, r in enumerate(roles) if r in SPINE]

    def depth(i):
        d = 0
        while parents[i] >= 0:
            i, d = parents[i], d + 1
        return d

    named = [found[r] for r in SPINE if r in found]
    if parents is not None and (len(spine) > len({roles[i] for i in spine}) or named != sorted(named, key=depth)):
        for r in SPINE:
            found.pop(r, None)
        found.update(zip(SPINE, sorted(spine, key=depth)))
    if "Hips" not in found:  # MakeHuman's pelvis is its ``root`` (a weightless floor root is dropped from real rigs)
        root = next((i for i, n in enumerate(names) if n.lower() == "root"), None)
        if root is not None:
            found["Hips"] = root
    return found
