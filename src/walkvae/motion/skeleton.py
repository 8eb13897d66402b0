"""The motion data model: :class:`Skeleton` and :class:`Motion`, small immutable types.

Arrays are in the units of ``conventions`` (metres, radians, w-first quaternions) once a motion has
passed the file boundary. Joints are stored in depth-first order, so ``parents[j] < j`` and the root
is joint 0 with parent ``-1``.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace

import numpy as np


@dataclass(frozen=True, eq=False)
class Skeleton:
    """A joint hierarchy.

    names      joint names, ``[J]``, unique
    parents    parent index per joint, ``[J]``, ``-1`` for the root, ``parents[j] < j``
    offsets    rest translation of each joint from its parent, ``[J, 3]``
    channels   BVH channel names per joint (``Xposition`` ... ``Zrotation``), kept for writing back
    end_sites  joint index -> offset ``[3]`` of the End Site below that joint
    """

    names: tuple[str, ...]
    parents: np.ndarray
    offsets: np.ndarray
    channels: tuple[tuple[str, ...], ...]
    end_sites: dict[int, np.ndarray] = field(default_factory=dict)

    def __post_init__(self):
        parents = np.asarray(self.parents, dtype=np.int64)
        if len(set(self.names)) != len(self.names):
            raise ValueError("Skeleton: duplicate joint names")
        if parents.shape != (len(self.names),) or parents[0] != -1 or np.any(parents[1:] >= np.arange(1, len(parents))):
            raise ValueError("Skeleton: parents must be [J] with the root first and parents[j] < j")
        object.__setattr__(self, "parents", parents)
        object.__setattr__(self, "offsets", np.asarray(self.offsets, dtype=np.float64).reshape(-1, 3))

    @property
    def num_joints(self) -> int:
        return len(self.names)

    def index(self, name: str) -> int:
        try:
            return self.names.index(name)
        except ValueError:
            raise KeyError(f"joint {name!r} not in skeleton ({', '.join(self.names)})") from None

    def rotation_order(self, joint: int) -> str:
        """Intrinsic Euler order of a joint's rotation channels, e.g. ``"ZYX"`` (``""`` if none)."""
        return "".join(c[0].upper() for c in self.channels[joint] if c.lower().endswith("rotation"))

    def has_position_channels(self, joint: int) -> bool:
        return any(c.lower().endswith("position") for c in self.channels[joint])

    def children(self, joint: int) -> list[int]:
        return [j for j, p in enumerate(self.parents) if p == joint]

    def scaled(self, factor: float) -> Skeleton:
        return replace(
            self,
            offsets=self.offsets * factor,
            end_sites={j: o * factor for j, o in self.end_sites.items()},
        )

    def same_as(self, other: Skeleton, atol: float = 1e-9) -> bool:
        return (
            self.names == other.names
            and np.array_equal(self.parents, other.parents)
            and np.allclose(self.offsets, other.offsets, atol=atol)
            and self.channels == other.channels
            and self.end_sites.keys() == other.end_sites.keys()
            and all(np.allclose(self.end_sites[j], other.end_sites[j], atol=atol) for j in self.end_sites)
        )


@dataclass(frozen=True, eq=False)
class Motion:
    """A clip of animation on a skeleton.

    rotations  local joint rotations, unit quaternions ``[F, J, 4]`` (w-first)
    positions  local joint translations ``[F, J, 3]`` in metres: the root's global position in
               ``positions[:, 0]``, and for every other joint its offset (or its animated position
               channels where the rig has them, as the Bandai rig does)
    fps        frames per second
    source     the file the clip came from (for messages and manifests)
    """

    skeleton: Skeleton
    rotations: np.ndarray
    positions: np.ndarray
    fps: float
    source: str = ""

    def __post_init__(self):
        f, j = self.rotations.shape[:2]
        if self.rotations.shape != (f, j, 4) or self.positions.shape != (f, j, 3):
            raise ValueError(
                f"Motion {self.source!r}: rotations {self.rotations.shape} / positions "
                f"{self.positions.shape} do not match [F, J, 4] / [F, J, 3]"
            )
        if j != self.skeleton.num_joints:
            raise ValueError(f"Motion {self.source!r}: {j} joints but skeleton has {self.skeleton.num_joints}")
        if self.fps <= 0:
            raise ValueError(f"Motion {self.source!r}: fps must be positive, got {self.fps}")

    @property
    def num_frames(self) -> int:
        return self.rotations.shape[0]

    @property
    def root_positions(self) -> np.ndarray:
        """Global root positions ``[F, 3]``."""
        return self.positions[:, 0]

    @property
    def duration(self) -> float:
        """Seconds from the first to the last frame."""
        return (self.num_frames - 1) / self.fps

    def frames(self, start: int, stop: int | None = None) -> Motion:
        return replace(self, rotations=self.rotations[start:stop], positions=self.positions[start:stop])

    def with_values(self, **changes) -> Motion:
        return replace(self, **changes)


def joints_from_config(cfg, where: str = "skeleton") -> tuple[tuple[str, ...], np.ndarray, np.ndarray]:
    """Names ``[J]``, parents ``[J]`` and rest offsets ``[J, 3]`` (m) of a skeleton config section
    (``conf/skeleton/common21.yaml``: ``joints: [{name, parent, offset}, ...]``, parents before children).

    The one reader of that section: a missing or bad entry is a ValueError naming ``where.joints[i].key``.
    """
    joints = cfg.get("joints") if hasattr(cfg, "get") else None
    if not joints:
        raise ValueError(f"{where}.joints: missing (a list of {{name, parent, offset}})")
    names: list[str] = []
    parents, offsets = [], []
    for i, joint in enumerate(joints):
        key = f"{where}.joints[{i}]"
        if not hasattr(joint, "get") or not isinstance(joint.get("name"), str):
            raise ValueError(f"{key}: expected {{name, parent, offset}}, got {joint!r}")
        name, parent, offset = joint["name"], joint.get("parent"), joint.get("offset")
        if name in names:
            raise ValueError(f"{key}.name: {name!r} appears twice")
        if (parent is None) != (i == 0) or (parent is not None and parent not in names):
            raise ValueError(f"{key}.parent: {parent!r} of {name!r} must be an earlier joint (null for the root only)")
        try:
            vector = np.asarray(offset, dtype=np.float64)
        except (TypeError, ValueError):
            vector = np.empty(0)
        if vector.shape != (3,) or not np.all(np.isfinite(vector)):
            raise ValueError(f"{key}.offset: expected 3 finite numbers (m), got {offset!r}")
        names.append(name)
        parents.append(-1 if parent is None else names.index(parent))
        offsets.append(vector)
    return tuple(names), np.asarray(parents, dtype=np.int64), np.stack(offsets)


def skeleton_from_config(cfg, where: str = "skeleton") -> Skeleton:
    """The :class:`Skeleton` of a skeleton config section (:func:`joints_from_config`), with the BVH channels
    a retargeted motion on it carries: every joint rotates (``Z Y X``), and the root and the joints below a
    joint with several children translate too (``walkvae.motion.retarget``: their offsets move with the
    source's in-between joints)."""
    names, parents, offsets = joints_from_config(cfg, where)
    translating = {j for j in range(1, len(names)) if np.sum(parents == parents[j]) > 1} | {0}
    channels = tuple(
        (("Xposition", "Yposition", "Zposition") if j in translating else ()) + ("Zrotation", "Yrotation", "Xrotation")
        for j in range(len(names))
    )
    return Skeleton(names, parents, offsets, channels)
