"""Append decoded clips into one long walk.

Each new clip (global positions ``[F, 21, 3]`` from :class:`~walkvae.synthesis.decode.Synthesizer`) is

1. **matched**: its leading leg chosen to fit the previous end — the paper's rule negates sliders 1 and 2
   (step lengths whose sign is the gait phase): ``"swap"`` alternates the leading leg from clip to clip
   (each clip negated relative to the previous one), ``"auto"`` decodes both signs and keeps the one whose
   first pose is nearer the previous last pose, ``"none"`` never negates;
2. **aligned**: rotated about +Y and translated on the ground so its first frame's root and heading equal
   the previous last frame's (root position and heading continue);
3. **blended**: the body-local pose difference at the seam is added to the clip and faded out with a
   raised cosine over ``blend_frames`` frames, so the pose is continuous at the seam;
4. optionally **made rigid**: projected onto the common skeleton's bone lengths
   (:class:`~walkvae.synthesis.export.RigidSkeleton`, ``synthesis.rigid_bones``), which the training data
   has exactly, so decoder error never stretches a bone and the BVH reproduces the walk exactly;
5. appended without its first frame (it coincides with the previous last), adding ``F - 1`` frames.

The very first clip is placed with its root at the origin facing +Z. Everything is deterministic, so a
sequence rebuilt from the same list of latents is identical (the app relies on this for BVH export).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import cache

import numpy as np

from walkvae.synthesis import body
from walkvae.synthesis.decode import Synthesizer
from walkvae.synthesis.export import RigidSkeleton

MATCH_MODES = ("auto", "swap", "none")


@dataclass(frozen=True)
class Seam:
    """How one clip was joined: the latent actually decoded, whether sliders 1/2 were negated, and the
    body-local pose jump at the seam before blending (mean per-joint distance, metres)."""

    latent: np.ndarray
    swapped: bool
    jump: float


def place_first(clip: np.ndarray) -> np.ndarray:
    """``clip [F, J, 3]`` moved so frame 0's root is at the origin facing +Z."""
    root, yaw = body.root_on_ground(clip[0]), body.heading(clip[0])
    return body.ground_transform(clip - root, -yaw, np.zeros(3))


def align_to(clip: np.ndarray, end_pose: np.ndarray) -> np.ndarray:
    """``clip [..., F, J, 3]`` rotated/translated on the ground so frame 0's root and heading equal
    ``end_pose [..., J, 3]``'s (leading axes: clips aligned each to its own end)."""
    start = clip[..., 0, :, :]
    yaw = body.wrap_angle(body.heading(end_pose) - body.heading(start))[..., None, None]
    return body.ground_transform(clip - body.root_on_ground(start)[..., None, None, :], yaw,
                                 body.root_on_ground(end_pose)[..., None, None, :])


def local_pose(pose: np.ndarray) -> np.ndarray:
    """Body-local joint positions ``[..., J, 3]`` of global ``[..., J, 3]``."""
    return body.to_local(pose, body.root_on_ground(pose), body.heading(pose))


def seam_jump(end_pose: np.ndarray, start_pose: np.ndarray) -> float:
    """Mean per-joint distance (metres) between two poses in their own body-local frames."""
    return float(np.mean(np.linalg.norm(local_pose(end_pose) - local_pose(start_pose), axis=-1)))


@cache
def fade_weights(num_frames: int, blend_frames: int) -> np.ndarray:
    """Raised-cosine weights ``[num_frames]``: 1 at frame 0 falling to 0 at ``blend_frames`` and after
    (read-only: one array per size, as every clip of a walk or an app has the same)."""
    if blend_frames <= 0:
        w = np.zeros(num_frames)
        w[0] = 1.0
    else:
        w = 0.5 * (1.0 + np.cos(np.pi * np.clip(np.arange(num_frames) / blend_frames, 0.0, 1.0)))
    w.setflags(write=False)
    return w


@cache
def fade_reach(num_frames: int, blend_frames: int) -> int:
    """How many leading frames :func:`fade_weights` weighs above zero."""
    weights = fade_weights(num_frames, blend_frames)
    return int(np.flatnonzero(weights)[-1]) + 1 if weights.any() else 0


def blend_into(clip: np.ndarray, end_pose: np.ndarray, blend_frames: int) -> np.ndarray:
    """An aligned ``clip [F, J, 3]`` whose body-local pose starts at ``end_pose``'s and fades back to its own.

    Each frame keeps its own root and heading; only the pose relative to them is offset.
    """
    root, yaw = body.root_on_ground(clip), body.heading(clip)
    local = body.to_local(clip, root, yaw)
    offset = local_pose(end_pose) - local[0]
    local = local + fade_weights(len(clip), blend_frames)[:, None, None] * offset
    return body.from_local(local, root, yaw)


def candidates(synth: Synthesizer, latent: np.ndarray, match: str,
               prev_swapped: bool = False) -> list[tuple[np.ndarray, bool]]:
    """The latents to try for a new clip, each with whether it is the leading-leg swap of ``latent``."""
    if match not in MATCH_MODES:
        raise ValueError(f"match must be one of {MATCH_MODES}, got {match!r}")
    latent = synth.check_latent(latent)
    swapped = synth.sliders.swap_leading_leg(latent)
    if match == "swap":
        return [(latent, False)] if prev_swapped else [(swapped, True)]
    return {"none": [(latent, False)], "auto": [(latent, False), (swapped, True)]}[match]


def next_clip(synth: Synthesizer, latent: np.ndarray, end_pose: np.ndarray | None, match: str = "auto",
              blend_frames: int = 12, prev_swapped: bool = False,
              rigid: RigidSkeleton | None = None) -> tuple[np.ndarray, Seam]:
    """The frames to append after ``end_pose [J, 3]`` (``None``: start a walk) for ``latent [c]``.

    Returns global positions ``[F - 1, J, 3]`` after a previous end (``[F, J, 3]`` for the first clip)
    and the :class:`Seam`. Leading-leg matching only applies after a previous end; ``prev_swapped`` is
    the previous clip's ``Seam.swapped`` (``"swap"`` alternates from it).
    """
    return next_clips(synth, [ClipAsk(latent, end_pose, match, prev_swapped)], blend_frames, rigid)[0]


@dataclass(frozen=True)
class ClipAsk:
    """One clip to decode for :func:`next_clips`: ``latent [c]`` appended after ``end_pose [J, 3]``
    (``None``: the first clip of a walk), its leading leg matched by ``match`` from the previous clip's
    ``Seam.swapped`` (``prev_swapped``)."""

    latent: np.ndarray
    end_pose: np.ndarray | None = None
    match: str = "auto"
    prev_swapped: bool = False


def next_clips(synth: Synthesizer, asks: list[ClipAsk], blend_frames: int = 12,
               rigid: RigidSkeleton | None = None) -> list[tuple[np.ndarray, Seam]]:
    """:func:`next_clip` for each of ``asks`` (clips of different walks: the app's concurrent requests).

    Every candidate of every clip goes through the decoder in one batch, the kept clips are aligned and
    blended at once and all frames go through one rigid projection: less CPU per clip than one call each.
    A clip does not depend on the others of its batch, but for rounding: the decoder's float32 sums and
    the projection's matrix products may round differently in a larger batch.
    """
    options = [candidates(synth, a.latent, a.match, a.prev_swapped) if a.end_pose is not None
               else [(synth.check_latent(a.latent), False)] for a in asks]
    bounds = np.cumsum([0] + [len(o) for o in options])  # ask i's candidates: rows bounds[i]:bounds[i + 1]
    features = synth.decode_features(np.stack([z for o in options for z, _ in o]))
    starts = synth.first_frames(features)
    following = [i for i, a in enumerate(asks) if a.end_pose is not None]
    ends = [np.asarray(asks[i].end_pose, dtype=np.float64) for i in following]
    poses = local_pose(np.concatenate([np.reshape(ends, (-1, *starts.shape[1:])), starts]))  # one pass for all
    end_local, start_local = poses[: len(ends)], poses[len(ends) :]
    chosen, seams = [], []  # after an end: the candidate nearer the end, integrated (only the one kept)
    for i in following:
        offsets = end_local[len(chosen)] - start_local[bounds[i] : bounds[i + 1]]
        jumps = np.mean(np.linalg.norm(offsets, axis=-1), axis=-1)
        best = int(np.argmin(jumps))
        chosen.append((np.asarray(synth.integrate(features[bounds[i] + best]), dtype=np.float64), offsets[best]))
        seams.append(Seam(options[i][best][0], options[i][best][1], float(jumps[best])))
    if chosen:
        joined = align_and_blend(np.stack([clip for clip, _ in chosen]), np.stack(ends),
                                 np.stack([offset for _, offset in chosen]), blend_frames)[:, 1:]
    results, after = [], iter(range(len(following)))
    for i, ask in enumerate(asks):
        if ask.end_pose is None:
            clip = place_first(np.asarray(synth.integrate(features[bounds[i]]), dtype=np.float64))
            results.append((clip, Seam(options[i][0][0], False, 0.0)))
        else:
            k = next(after)
            results.append((joined[k], seams[k]))
    if rigid is None:
        return results
    projected = rigid.project(np.concatenate([frames for frames, _ in results]))
    pieces = np.split(projected, np.cumsum([len(frames) for frames, _ in results])[:-1])
    return [(piece, seam) for piece, (_, seam) in zip(pieces, results, strict=True)]


def align_and_blend(clip: np.ndarray, end_pose: np.ndarray, offset: np.ndarray, blend_frames: int) -> np.ndarray:
    """``blend_into(align_to(clip, end_pose), end_pose, blend_frames)`` for the body-local pose difference
    ``offset [..., J, 3]`` at the seam (``local_pose(end_pose) - local_pose(clip[0])``, both already known);
    ``clip [..., F, J, 3]`` and ``end_pose [..., J, 3]`` (leading axes: many clips at once).

    Turning and moving a clip on the ground leaves its body-local poses as they were, so blending adds
    each frame's faded offset turned by that frame's heading: no round trip through the body-local frame,
    and only the frames the fade reaches are touched.
    """
    aligned = align_to(clip, end_pose)
    frames = clip.shape[-3]
    weights, reach = fade_weights(frames, blend_frames), fade_reach(frames, blend_frames)
    yaw = body.heading(aligned[..., :reach, :, :])
    aligned[..., :reach, :, :] += weights[:reach, None, None] * body.rotate_y(offset[..., None, :, :], yaw[..., None])
    return aligned


@dataclass
class Walk:
    """A long motion built clip by clip: ``positions [N, J, 3]`` and one :class:`Seam` per clip."""

    synth: Synthesizer
    match: str = "auto"
    blend_frames: int = 12
    rigid: RigidSkeleton | None = None
    segments: list[np.ndarray] = field(default_factory=list)
    seams: list[Seam] = field(default_factory=list)

    @property
    def positions(self) -> np.ndarray:
        return np.concatenate(self.segments) if self.segments else np.zeros((0, 21, 3))

    @property
    def num_frames(self) -> int:
        return sum(len(s) for s in self.segments)

    def append(self, latent: np.ndarray) -> Seam:
        end = self.segments[-1][-1] if self.segments else None
        prev_swapped = self.seams[-1].swapped if self.seams else False
        frames, seam = next_clip(self.synth, latent, end, self.match, self.blend_frames, prev_swapped, self.rigid)
        self.segments.append(frames)
        self.seams.append(seam)
        return seam

    def replace_last(self, latent: np.ndarray) -> Seam:
        """Re-decode the last clip with a new latent (a slider being dragged)."""
        if not self.segments:
            return self.append(latent)
        self.segments.pop()
        self.seams.pop()
        return self.append(latent)


def build_walk(synth: Synthesizer, latents: np.ndarray, match: str = "auto", blend_frames: int = 12,
               rigid: RigidSkeleton | None = None) -> Walk:
    """The walk made by appending one clip per latent in ``latents [K, c]``."""
    walk = Walk(synth, match, blend_frames, rigid)
    for z in np.asarray(latents, dtype=np.float64):
        walk.append(z)
    return walk
