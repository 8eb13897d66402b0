"""A draft rig map (``conf/rig/<rig>.yaml``) from a BVH skeleton's joint names.

``walkvae rig draft FILE.bvh`` calls :func:`draft_map` and :func:`format_map`. Names are matched after
two normalisations:

- **side** (:func:`split_side`): ``Left``/``Right`` anywhere, ``L_``/``L ``/``l.`` in front, ``_L``/``.L``/
  ``_l`` behind, a lowercase ``l``/``r`` before a capital (Daz: ``lThigh``), a capital ``L``/``R`` before a
  capital (Motionbuilder: ``LHipJoint``);
- **base**: the rest of the name without namespaces (``mixamorig:``), rig prefixes (``Bip01``, ``CC_Base_``,
  ``joint_``) and separators, lower case.

Limb joints are matched by base name (a table of Motionbuilder, Daz, 3ds Max biped, Mixamo, Bandai and
Unreal/CC names), each below the joint matched before it in its chain. The chest is the joint both upper
arms hang from (or, where that is a neck joint as on a 3ds Max biped, the spine joint below it); the
spine and neck joints are found on the chains hips → chest and chest → head. A foot
without a toe joint maps its toe to the foot's End Site; a hand without fingers to a point 4 cm along
the hand's bone axis (as ``conf/rig/bandai.yaml``). What is not found is left out and listed. Where the
bind pose is an upright T-pose facing +Z, :func:`bind_rest_directions` drafts the ``rest_directions``
of the bones bent differently from the common rest.
"""

from __future__ import annotations

import re
from dataclasses import dataclass

import numpy as np

from walkvae.motion.skeleton import Skeleton

# Base names per common joint (sided ones without their side), best first.
SIDED = {
    "UpLeg": ("upleg", "thigh", "upperleg", "thighbend"),
    "Leg": ("leg", "shin", "calf", "lowerleg", "knee", "shinbend"),
    "Foot": ("foot", "ankle"),
    "ToeBase": ("toebase", "toe", "toes", "ball", "toe0", "toe01", "toesbase"),
    "Arm": ("arm", "upperarm", "uparm", "shldr", "shldrbend", "shoulder"),
    "ForeArm": ("forearm", "lowerarm", "forearmbend", "elbow"),
    "Hand": ("hand", "wrist"),
    "HandIndex1": ("handindex1", "index1", "indexfinger1", "index01", "finger1", "fingerindex1"),
}
HIPS = ("hips", "hip", "pelvis")
SPINE = ("spine", "abdomen", "waist", "torso", "spinelower", "abdomenlower")
NECK = ("neck",)
HEAD = ("head",)
PREFIXES = re.compile(r"^(?i:bip0*1|biped0*1|cc_base|joint|def|mixamorig\d*)(?=[\s_.\-]|[A-Z]|$)[\s_.\-]*")
LEG_CHAIN = ("UpLeg", "Leg", "Foot", "ToeBase")
ARM_CHAIN = ("Arm", "ForeArm", "Hand", "HandIndex1")
FINGER_POINT_M = 0.04  # a hand without fingers: the index point this far along the hand's bone axis


def split_side(name: str) -> tuple[str | None, str]:
    """``("Left" | "Right" | None, base)`` of a joint name, e.g. ``"mixamorig:LeftUpLeg"`` →
    ``("Left", "upleg")``, ``"Bip01 L Thigh"`` → ``("Left", "thigh")``, ``"thigh_l"`` → ``("Left", "thigh")``."""
    n = name.split(":")[-1].strip()
    stripped = PREFIXES.sub("", n)
    n = stripped or n
    side, rest = None, n
    patterns = (
        r"(?i)(left|right)",  # LeftUpLeg, UpperLeg_Left
        r"^([LRlr])[\s_.\-]",  # L_Thigh, L Thigh, l.thigh
        r"[\s_.\-]([LRlr])$",  # thigh_l, UpperLeg_L, thigh.L
        r"^([lr])(?=[A-Z0-9])",  # lThigh (Daz)
        r"^([LR])(?=[A-Z])",  # LHipJoint (Motionbuilder)
    )
    for pattern in patterns:
        m = re.search(pattern, n)
        if m:
            side = "Left" if m.group(1)[0] in "lL" else "Right"
            rest = n[: m.start(1)] + n[m.end(1) :]
            break
    return side, re.sub(r"[^a-z0-9]", "", rest.lower())


@dataclass(frozen=True)
class Draft:
    """A drafted map.

    joints     common joint -> map entry (a source joint name, ``{"end_site": J}`` or
               ``{"joint": J, "offset_m": [x, y, z]}``), common-skeleton order, only those found
    notes      common joint -> a remark written beside its line (a fallback used)
    missing    common joints not found, with why
    unit_scale a guess of the file's metres per unit from the bind leg length (``None``: no legs)
    """

    joints: dict[str, object]
    notes: dict[str, str]
    missing: dict[str, str]
    unit_scale: float | None


def _descendants(sk: Skeleton, joint: int) -> set[int]:
    out = {joint}
    for j in range(joint + 1, sk.num_joints):
        if sk.parents[j] in out:
            out.add(j)
    return out - {joint}


def _ancestors(sk: Skeleton, joint: int) -> list[int]:
    """``joint``'s ancestors, nearest first."""
    chain = []
    while sk.parents[joint] >= 0:
        joint = int(sk.parents[joint])
        chain.append(joint)
    return chain


def _find(parsed: list[tuple[str | None, str]], side: str | None, bases: tuple[str, ...], among) -> int | None:
    """The first joint of ``among`` (depth-first order) with ``side`` and a base of ``bases``, best base first."""
    for base in bases:
        for j in among:
            if parsed[j] == (side, base):
                return j
    return None


def _chain(sk, parsed, side: str, names: tuple[str, ...], below: set[int]) -> dict[str, int]:
    found, among = {}, below
    for part in names:
        j = _find(parsed, side, SIDED[part], sorted(among))
        if j is None:
            break
        found[f"{side}{part}"] = j
        among = _descendants(sk, j)
    return found


def _between(sk: Skeleton, top: int, bottom: int) -> list[int]:
    """Joints strictly between ``top`` and its descendant ``bottom``, top first."""
    chain = _ancestors(sk, bottom)
    return list(reversed(chain[: chain.index(top)])) if top in chain else []


def _pick(sk, parsed, chain: list[int], bases: tuple[str, ...], last: bool = False) -> int | None:
    """On ``chain``, the first (``last``: last) joint whose base starts with one of ``bases`` and that is
    not at its parent's position; else the first (last) such joint at all."""
    named = [j for j in chain if parsed[j][0] is None and parsed[j][1].startswith(bases)]
    real = [j for j in named if np.linalg.norm(sk.offsets[j]) > 1e-9]
    for group in (real, named):
        if group:
            return group[-1] if last else group[0]
    return None


def _unit_scale(sk: Skeleton, found: dict[str, int]) -> float | None:
    """Metres per file unit that make the bind legs (thigh → ankle) about 0.8 m long, snapped to a
    common unit when within 20 %."""
    lengths = []
    for side in ("Left", "Right"):
        if f"{side}UpLeg" in found and f"{side}Foot" in found:
            foot = found[f"{side}Foot"]
            below_hip = _between(sk, found[f"{side}UpLeg"], foot) + [foot]
            lengths.append(sum(float(np.linalg.norm(sk.offsets[j])) for j in below_hip))
    if not lengths or np.mean(lengths) <= 0:
        return None
    guess = 0.8 / float(np.mean(lengths))
    for unit in (1.0, 0.01, 0.001, 0.0254, 0.056444):
        if abs(np.log(guess / unit)) < np.log(1.2):
            return unit
    return float(f"{guess:.4g}")


def draft_map(sk: Skeleton, common_names: tuple[str, ...]) -> Draft:
    """Match ``sk``'s joint names to the common joints (see the module docstring)."""
    parsed = [split_side(n) for n in sk.names]
    everything = set(range(sk.num_joints))
    found: dict[str, int] = {}
    hips = _find(parsed, None, HIPS, range(sk.num_joints))
    for side in ("Left", "Right"):
        found.update(_chain(sk, parsed, side, LEG_CHAIN, _descendants(sk, hips) if hips is not None else everything))
        found.update(_chain(sk, parsed, side, ARM_CHAIN, everything))
    arms = [found.get("LeftArm"), found.get("RightArm")]
    if hips is None and "LeftUpLeg" in found and "RightUpLeg" in found:  # the joint both legs hang from
        left = _ancestors(sk, found["LeftUpLeg"])
        hips = next((j for j in left if j in _ancestors(sk, found["RightUpLeg"])), None)
    chest = None
    if None not in arms:
        left = _ancestors(sk, arms[0])
        chest = next((j for j in left if j in _ancestors(sk, arms[1])), None)
    neck = None
    if chest is not None and parsed[chest][0] is None and parsed[chest][1].startswith(NECK):
        # 3ds Max biped: the clavicles hang from the neck joint; the chest is the spine joint below it.
        neck, chest = chest, next((j for j in _ancestors(sk, chest) if parsed[j][1].startswith(SPINE)), None)
    if hips is not None:
        found["Hips"] = hips
    if chest is not None and hips is not None and chest != hips:
        found["Spine1"] = chest
        spine = _pick(sk, parsed, _between(sk, hips, chest), SPINE)
        if spine is None:
            spine = next((j for j in _between(sk, hips, chest) if np.linalg.norm(sk.offsets[j]) > 1e-9), None)
        if spine is not None:
            found["Spine"] = spine
    if chest is not None:
        head = _find(parsed, None, HEAD, sorted(_descendants(sk, chest)))
        if head is not None:
            found["Head"] = head
            neck = neck if neck is not None else _pick(sk, parsed, _between(sk, chest, head), NECK, last=True)
            if neck is not None:
                found["Neck1"] = neck

    joints, notes, missing = {}, {}, {}
    for name in common_names:
        if name in found:
            joints[name] = sk.names[found[name]]
            continue
        side = "Left" if name.startswith("Left") else "Right" if name.startswith("Right") else ""
        end = found.get(f"{side}Foot") if name.endswith("ToeBase") else found.get(f"{side}Hand")
        if name.endswith("ToeBase") and end is not None and end in sk.end_sites:
            joints[name] = {"end_site": sk.names[end]}
            notes[name] = "no toe joint: the foot's End Site (check it is the ball of the foot)"
        elif name.endswith("HandIndex1") and end is not None and np.linalg.norm(sk.offsets[end]) > 1e-9:
            axis = sk.offsets[end] / np.linalg.norm(sk.offsets[end])
            offset = [round(float(v) * FINGER_POINT_M, 4) + 0.0 for v in axis]
            joints[name] = {"joint": sk.names[end], "offset_m": offset}
            notes[name] = f"no finger joint: {FINGER_POINT_M * 100:.0f} cm along the hand's bone axis (forearm -> hand)"
        else:
            missing[name] = "no joint with a matching name" + (f" below {sk.names[end]}" if end is not None else "")
    return Draft(joints, notes, missing, _unit_scale(sk, found))


# Bones (named by the common joint they end at) whose rest bend from their parent bone rigs often differ
# in (bent elbows and wrists, a head tilted forward, bent knees, a higher ankle), parents first.
BENDS = ("Head", "LeftFoot", "LeftToeBase", "LeftHand", "LeftHandIndex1",
         "RightFoot", "RightToeBase", "RightHand", "RightHandIndex1")  # fmt: skip
# A smaller difference from the common rest bend is left alone. Knees, elbows and wrists are straight
# in the common rest and on every CMU subject's bind; heads and ankles differ between people (the 18 CMU
# subjects' binds: heads up to 12° and ankles up to 7° off the common rest, which is their mean).
BEND_MIN_DEG = {"Head": 15.0, "ToeBase": 10.0}
BEND_MIN_DEG_DEFAULT = 5.0
PARENT_MAX_DEG = 15.0  # a parent bone further than this from the common one: the bone is turned with it


def _unit(v: np.ndarray) -> np.ndarray:
    return v / np.linalg.norm(v)


def _deg(a: np.ndarray, b: np.ndarray) -> float:
    return float(np.degrees(np.arccos(np.clip(_unit(a) @ _unit(b), -1.0, 1.0))))


def upright_tpose(points: dict[str, np.ndarray]) -> list[str]:
    """Why the bind pose (mapped points ``common joint -> [3]``) is no upright T-pose facing +Z, Y up,
    left on +X (empty: it is one)."""
    checks = (
        ("the spine points up (+Y)", points["Spine1"] - points["Hips"], np.array([0.0, 1.0, 0.0])),
        ("the left arm points along +X", points["LeftHand"] - points["LeftArm"], np.array([1.0, 0.0, 0.0])),
        ("the right arm points along -X", points["RightHand"] - points["RightArm"], np.array([-1.0, 0.0, 0.0])),
        ("the legs point down (-Y)", points["LeftFoot"] - points["LeftUpLeg"], np.array([0.0, -1.0, 0.0])),
    )
    why = [what for what, v, axis in checks if np.linalg.norm(v) < 1e-9 or _deg(v, axis) > 30.0]
    if not why and (points["LeftToeBase"] - points["LeftFoot"])[2] <= 0:
        why.append("the feet point forward (+Z)")
    return why


NO_POSE_MAX_DEG = 60.0  # legs (hip -> ankle) within this of the spine's direction: the bind is no pose


def no_pose_bind(points: dict[str, np.ndarray]) -> str | None:
    """Why the bind pose (mapped points ``common joint -> [3]``) is no pose at all, or ``None``: its legs
    point the way its spine does (bones along their joints' local axes), within :data:`NO_POSE_MAX_DEG`."""
    legs = points["LeftFoot"] - points["LeftUpLeg"] + points["RightFoot"] - points["RightUpLeg"]
    spine = points["Spine1"] - points["Spine"]
    if min(np.linalg.norm(legs), np.linalg.norm(spine)) < 1e-9:
        return None
    angle = _deg(legs, spine)
    return f"its legs point {angle:.0f}° from where its spine points" if angle < NO_POSE_MAX_DEG else None


def bind_rest_directions(points: dict[str, np.ndarray], common: Skeleton) -> dict[str, list[float]]:
    """``rest_directions`` for a rig whose bind pose (mapped points ``common joint -> [3]``) is an upright
    T-pose facing +Z: each bone of :data:`BENDS` whose bend from its parent bone differs from the common
    rest bend by more than :data:`BEND_MIN_DEG` (5° for knees, elbows and wrists), as its bind
    direction — turned with its parent bone onto the common parent bone where that is more than
    :data:`PARENT_MAX_DEG` off (the common rest splays the legs 20°), so the retarget measures the
    rig's own bend. Midline bones keep x = 0."""
    from walkvae.motion import quat
    from walkvae.motion.retarget import bend_difference

    out: dict[str, np.ndarray] = {}
    turn: dict[str, np.ndarray] = {}
    for name in BENDS:
        c = common.index(name)
        p = common.parents[c]
        pp = common.parents[p]
        parent, joint = common.names[p], common.names[pp]
        bone, parent_bone = points[name] - points[parent], points[parent] - points[joint]
        if min(np.linalg.norm(bone), np.linalg.norm(parent_bone)) < 1e-9:
            continue
        common_bones = (_unit(common.offsets[p]), _unit(common.offsets[c]))
        if parent in out:
            q = turn[parent]
        elif _deg(parent_bone, common.offsets[p]) > PARENT_MAX_DEG:
            q = quat.between(_unit(parent_bone), common_bones[0])
        else:
            q = quat.identity()
        direction = quat.rotate(q, _unit(bone))
        if not name.startswith(("Left", "Right")):
            direction = _unit(direction * np.array([0.0, 1.0, 1.0]))
        bend = bend_difference(common_bones, (out.get(parent, common_bones[0]), direction))
        limit = next((v for k, v in BEND_MIN_DEG.items() if name.endswith(k)), BEND_MIN_DEG_DEFAULT)
        if abs(np.degrees(bend)) > limit:
            out[name], turn[name] = direction, q
    return {k: [round(float(x), 4) + 0.0 for x in v] for k, v in out.items()}


def _entry_text(entry) -> str:
    if isinstance(entry, str):
        return entry if re.fullmatch(r"[A-Za-z_][\w.\-]*", entry) else f"'{entry}'"
    key, value = next(iter(entry.items()))
    if key == "end_site":
        return f"{{end_site: {_entry_text(value)}}}"
    return f"{{joint: {_entry_text(entry['joint'])}, offset_m: [{', '.join(str(v) for v in entry['offset_m'])}]}}"


def format_map(draft: Draft, name: str, source_file: str, source_names: tuple[str, ...],
               rest: dict[str, list[float]] | None = None, not_tpose: list[str] | None = None,
               no_pose: str | None = None, up: str | None = None) -> str:  # fmt: skip
    """The draft as the text of ``conf/rig/<name>.yaml`` (same schema as the committed maps), with the
    common joints it did not find as ``TODO`` comments; ``rest`` (:func:`bind_rest_directions`) as its
    ``rest_directions``, or, where ``not_tpose`` says why the bind is no T-pose, a ``TODO`` to measure them.
    ``no_pose`` (:func:`no_pose_bind`: the bind is no pose at all) gives ``bind_pose: none`` instead of
    that ``TODO``; ``up``, the file's up axis where it is not ``+y``, gives ``up_axis: auto``."""
    lines = [
        f"# Draft rig map {name!r}, matched by joint name from {source_file} (walkvae rig draft).",
        "# Check every line, then run: walkvae rig check " + name,
        f"# Source joints ({len(source_names)}): {' '.join(source_names)}",
    ]
    if draft.unit_scale is not None:
        lines.append(f"# The bind legs suggest unit_scale: {draft.unit_scale} (metres per file unit) for the source.")
    lines.append("joints:")
    for joint, entry in draft.joints.items():
        note = f"  # {draft.notes[joint]}" if joint in draft.notes else ""
        lines.append(f"  {joint}: {_entry_text(entry)}{note}")
    for joint, why in draft.missing.items():
        lines.append(f"  # TODO {joint}: {why}; map it: a joint, {{end_site: J}} or {{joint: J, offset_m: [x, y, z]}}")
    points = (e if isinstance(e, str) else e.get("joint", e.get("end_site")) for e in draft.joints.values())
    required = list(dict.fromkeys(points))
    lines.append(f"required: [{', '.join(_entry_text(r) for r in required)}]")
    if up:
        lines.append(f"# The head is above the feet along {up} in {source_file}, not +y: each file is turned to Y-up")
        lines.append("# by the axis its head is above its feet along (use up_axis: z if every file is Z-up).")
        lines.append("up_axis: auto")
    if no_pose:
        lines.append(f"# The bind pose (all rotations zero) is no pose: {no_pose}. Nothing is taken from")
        lines.append("# it; the common bones follow the source's world directions (README: Adding a rig, step 4).")
        lines.append("bind_pose: none")
        lines.append("rest_directions: {}")
        return "\n".join(lines) + "\n"
    if not_tpose:
        lines.append("# TODO rest_directions: the bind pose is no upright T-pose facing +Z (not so: "
                     f"{'; '.join(not_tpose)}),")
        lines.append("# so the rest directions must be measured (README: Adding a rig; conf/rig/bandai.yaml).")
    elif rest:
        lines.append("# From the bind pose (an upright T-pose facing +Z): bones whose bend from their parent bone is")
        lines.append("# off the common rest bend (bent knees, elbows or wrists by 5°, a head by 15°).")
    if rest and not not_tpose:
        lines.append("rest_directions:")
        lines += [f"  {joint}: [{', '.join(f'{v:.4f}' for v in d)}]" for joint, d in rest.items()]
    else:
        lines.append("rest_directions: {}")
    return "\n".join(lines) + "\n"
