"""Benchmark: the same CMU clips on two rigs (Motionbuilder and Daz-style) after retargeting.

For every clip of ../shared/mocap/cmu_daz that is also in ../shared/mocap/cmu: read both files, drop
the T-pose (and its blend) as ingest does, align them on the file frames (a Daz-style file always has
a T-pose frame 0, a CMU file converted from ASF/AMC has none), resample to the working rate, retarget
each with its rig map (conf/rig/cmu_motionbuilder.yaml, conf/rig/cmu_daz.yaml), then compare

- the body-local joint positions of the features (``walkvae.features.local_frame``), per joint group
  and over all 21 joints: mean and 95th percentile of the distance, frame by frame;
- the gait factors of the 1-second windows: step length per leg and turning per window.

Also prints each rig's retarget report figures (mean over clips). ``--save FILE`` stores the features
of every Motionbuilder, Daz-style and (``--bandai N``) Bandai clip; ``--baseline FILE`` compares this
run's features with such a file (e.g. one saved by an earlier version of the code) per rig and joint
group. One run, figures measured in it printed; no assertions.

``--odd-bind`` adds the rigs whose bind pose is no pose: each Motionbuilder clip re-expressed
(``walkvae.motion.rebind``) with every bone along its local +Y, the root on the hip-joint line, a
different Euler order per joint, every other clip Z-up, written as BVH and read back, then retargeted
with the Motionbuilder map plus ``bind_pose: none`` and ``up_axis: auto`` ("declared"), and with the
Motionbuilder map as it is ("undeclared"), each compared with the Motionbuilder clip on its own map.

    .venv/bin/python bench/retarget.py [--clips 02_01 07_01] [--bandai 40] [--save F] [--baseline F] [--per-joint]
                                       [--odd-bind] [--flexion] [--agree R] [OVERRIDE ...]

``--flexion`` compares the knee and elbow flexion of the two files themselves (each on its own joints,
relative to its bind): a gap there is in the motion the files hold, which no retarget can close.

Where the two files of a clip hold different motion (their own knee flexion over time correlates by
less than ``--agree``: CMU 07_12 and 09_10, whose Daz-style files hold the knees straight for long
stretches of the walk), the clip is listed and the tables show both all clips and the clips whose files
agree. Two more rows say what the gap is made of: what is left after taking out the best constant
offset per joint (the most any one rig map's rest correction could remove) and per joint and clip
(the subjects' own bind layouts too); and the files' own feet, each relative to its hip joint on the
file's own skeleton (world axes, both scaled to one leg length): what the retarget is given.

Targets (issue 12): Motionbuilder vs Daz-style ≤ 2 cm mean and ≤ 4 cm p95 over all joints, step
lengths within 2 cm, turning within 1° per window.
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np

from walkvae.common_skeleton import common_skeleton
from walkvae.config import PROJECT_ROOT, compose
from walkvae.data.ingest import Source, drop_tpose, tpose_settings
from walkvae.features import local_frame as lf
from walkvae.features.windows import ClipInput, FeatureConfig, clip_windows
from walkvae.motion import quat
from walkvae.motion import retarget as rt
from walkvae.motion.bvh import read_bvh
from walkvae.motion.fk import fk, global_positions, motion_fk
from walkvae.motion.resample import resample

GROUPS = {
    "hips+spine+head": ("Hips", "Spine", "Spine1", "Neck1", "Head"),
    "legs": ("LeftUpLeg", "LeftLeg", "RightUpLeg", "RightLeg"),
    "feet": ("LeftFoot", "LeftToeBase", "RightFoot", "RightToeBase"),
    "arms": ("LeftArm", "LeftForeArm", "RightArm", "RightForeArm"),
    "hands": ("LeftHand", "LeftHandIndex1", "RightHand", "RightHandIndex1"),
    "all 21": common_skeleton().names,
}
RIGS = {"cmu": "cmu_motionbuilder", "cmu_daz": "cmu_daz", "bandai": "bandai"}


def source(params: dict, name: str) -> tuple[Source, Path]:
    cfg = dict(params["data"]["sources"][name])
    src = Source.from_config(name, cfg, PROJECT_ROOT)
    return src, src.root


def read_clip(path: Path, src: Source, settings) -> tuple[object, int]:
    """The motion after its T-pose (and blend), and how many file frames that dropped."""
    motion = read_bvh(path, src.unit_scale, fps=src.fps)
    motion, dropped = drop_tpose(motion, src, settings)
    return motion, int(dropped)


def retarget_features(motion, rig: str, common, settings, fcfg: FeatureConfig, clip: str):
    """Body-local features ``[F, 66]``, window factors and the retarget report of one clip."""
    out, report = rt.retarget(motion, rt.load_rig(rig, common), common, settings, clip)
    positions = global_positions(out)
    roles = lf.JointRoles.from_names(common_skeleton().names, fcfg.roles)
    feats, _ = lf.features(positions, out.fps, roles, fcfg.facing_sigma_s, fcfg.ground_percentile)
    _, _, factors = clip_windows(ClipInput("bench", clip, "s", positions, out.fps), fcfg)
    return feats, factors, report


def joint_distances(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Per frame and joint, the distance ``[F, 21]`` between the body-local positions of two feature sets."""
    n = min(len(a), len(b))
    j = lf.num_joints()
    pa = a[:n, : 3 * j].reshape(n, j, 3)
    pb = b[:n, : 3 * j].reshape(n, j, 3)
    return np.linalg.norm(pa - pb, axis=-1)


def joint_offsets(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Per frame and joint, the body-local offset ``[F, 21, 3]`` of the second feature set's joints from
    the first's (x left, y up, z forward)."""
    n = min(len(a), len(b))
    j = lf.num_joints()
    return (b[:n, : 3 * j] - a[:n, : 3 * j]).reshape(n, j, 3)


def group_table(distances: np.ndarray) -> dict[str, tuple[float, float]]:
    """Mean and p95 (cm) per joint group of distances ``[F, 21]``."""
    index = common_skeleton().index
    return {
        g: (100 * float(np.mean(distances[:, [index(j) for j in js]])),
            100 * float(np.percentile(distances[:, [index(j) for j in js]], 95)))
        for g, js in GROUPS.items()
    }  # fmt: skip


def print_table(title: str, rows: dict[str, dict[str, tuple[float, float]]]) -> None:
    width = max([28] + [len(name) + 1 for name in rows])
    print(f"\n{title} (cm, mean / p95 over frames)")
    print(" " * width + "".join(f"{g:>18s}" for g in GROUPS))
    for name, table in rows.items():
        print(f"{name:{width}s}" + "".join(f"{m:>9.2f} / {p:<6.2f}" for m, p in table.values()))


def report_means(reports: list[dict]) -> str:
    keys = ("scale", "feet_residual_mean_m", "hands_residual_mean_m", "contact_toe_height_mean_m", "sliding_mps")
    return ", ".join(f"{k} {np.nanmean([r[k] for r in reports]):.4f}" for k in keys)


def odd_bind_rows(names, mb_root: Path, mb_src, tpose, fps: float, common, settings, fcfg) -> None:
    """The ``--odd-bind`` table: converted clips (declared / undeclared map) vs the Motionbuilder clips."""
    import tempfile

    import yaml

    from walkvae.motion.bvh import write_bvh
    from walkvae.motion.rebind import odd_bind, z_up

    cfg = yaml.safe_load((PROJECT_ROOT / "conf" / "rig" / f"{RIGS['cmu']}.yaml").read_text())
    rigs = {
        "declared": rt.rig_from_config("odd_bind", {**cfg, "bind_pose": "none", "up_axis": "auto"}, common),
        "undeclared": rt.rig_from_config("odd_bind_undeclared", cfg, common),
    }
    mb_rig = rt.load_rig(RIGS["cmu"], common)
    no_bind = rt.rig_from_config("cmu_no_bind", {**cfg, "bind_pose": "none"}, common)
    dist: dict[str, list] = {}
    with tempfile.TemporaryDirectory() as tmp:
        for i, name in enumerate(names):
            motion, _ = read_clip(mb_root / f"{name}.bvh", mb_src, tpose)
            base = features_of(resample(motion, fps), mb_rig, common, settings, fcfg, name)
            same_keys = features_of(resample(motion, fps), no_bind, common, settings, fcfg, name)
            dist.setdefault("cmu with bind_pose: none vs cmu", []).append(joint_distances(base, same_keys))
            odd = odd_bind(motion, ("LeftUpLeg", "RightUpLeg"))
            odd = z_up(odd) if i % 2 else odd
            path = Path(tmp) / f"{name}.bvh"
            write_bvh(odd, path, unit_scale=0.01)
            converted = resample(read_bvh(path, 0.01), fps)
            axes = "Z-up" if i % 2 else "Y-up"
            for key, rig in rigs.items():
                try:
                    feats = features_of(converted, rig, common, settings, fcfg, name)
                except (rt.RetargetError, ValueError) as err:
                    print(f"  {key} {name}: failed: {err}")
                    continue
                dist.setdefault(f"{key}, {axes} vs cmu", []).append(joint_distances(base, feats))
                if key == "declared":
                    dist.setdefault(f"{key}, {axes} vs cmu bind_pose: none", []).append(
                        joint_distances(same_keys, feats))
    print_table(f"odd-bind rig ({len(names)} clips, every other one Z-up) vs the Motionbuilder clips",
                {k: group_table(np.concatenate(v)) for k, v in dist.items()})  # fmt: skip


#: Joint angles that mean the same on any rig: (name, the three common joints whose mapped source points make it).
FLEXIONS = {"knee": ("UpLeg", "Leg", "Foot"), "elbow": ("Arm", "ForeArm", "Hand")}


def file_points(motion, rig, common) -> tuple[np.ndarray, np.ndarray]:
    """A source file's own mapped joints ``[F, 21, 3]`` (world) and the same in its bind pose ``[1, 21, 3]``:
    the motion the file holds, before any retarget (one forward kinematics for every figure made of it)."""
    g_rot, g_pos = motion_fk(motion)
    bound = rt.bind_map(rig, motion.skeleton, common)
    zero = quat.identity((1, motion.skeleton.num_joints))
    bind = rt.source_points(zero, fk(zero, motion.skeleton.offsets[None], motion.skeleton.parents)[1], bound)
    return rt.source_points(g_rot, g_pos, bound), bind


def flexions(points: np.ndarray, bind: np.ndarray, common) -> dict[str, np.ndarray]:
    """Knee and elbow flexion per frame (degrees, both sides pooled ``[F, 2]``) of a file's
    :func:`file_points`, relative to its bind pose: what the file says the limb does, before any
    retarget. Two files of one capture should agree; where they do not, no retarget can make them."""
    index = common.skeleton.names.index
    out = {}
    for name, (a, b, c) in FLEXIONS.items():
        angle = []
        for side in ("Left", "Right"):
            ia, ib, ic = (index(side + j) for j in (a, b, c))
            angle.append(bend_deg(points, ia, ib, ic) - bend_deg(bind, ia, ib, ic)[0])
        out[name] = np.stack(angle, axis=-1)
    return out


def bend_deg(points: np.ndarray, a: int, b: int, c: int) -> np.ndarray:
    """Angle ``[F]`` (degrees) between the bones a->b and b->c of points ``[F, J, 3]``."""
    u, v = points[:, b] - points[:, a], points[:, c] - points[:, b]
    cos = np.sum(u * v, axis=-1) / (np.linalg.norm(u, axis=-1) * np.linalg.norm(v, axis=-1))
    return np.degrees(np.arccos(np.clip(cos, -1.0, 1.0)))


def flexion_agreement(a: np.ndarray, b: np.ndarray) -> float:
    """Correlation over time of two files' knee flexion ``[F, 2]`` (both sides pooled): near 1 where the
    files hold the same motion."""
    n = min(len(a), len(b))
    return float(np.corrcoef(a[:n].ravel(), b[:n].ravel())[0, 1])


def without_constant(offsets: list[np.ndarray], per_clip: bool) -> np.ndarray:
    """Distances ``[F, 21]`` of per-frame joint offsets ``[F, 21, 3]`` (one array per clip) after taking out
    their mean offset per joint, over all clips or per clip."""
    if per_clip:
        return np.concatenate([np.linalg.norm(o - o.mean(axis=0), axis=-1) for o in offsets])
    every = np.concatenate(offsets)
    return np.linalg.norm(every - every.mean(axis=0), axis=-1)


#: The feet joints, each with the hip joint it is measured from.
FEET = (("LeftFoot", "LeftUpLeg"), ("LeftToeBase", "LeftUpLeg"), ("RightFoot", "RightUpLeg"),
        ("RightToeBase", "RightUpLeg"))


def scaled_to_common_leg(points: np.ndarray, common) -> np.ndarray:
    """:func:`file_points` scaled so that their leg (hip joint to knee to ankle, median over the clip) is
    the common skeleton's."""
    index = common.skeleton.names.index
    hip, knee, ankle = (points[:, index(j)] for j in ("LeftUpLeg", "LeftLeg", "LeftFoot"))
    leg = np.median(np.linalg.norm(knee - hip, axis=-1) + np.linalg.norm(ankle - knee, axis=-1))
    return points * (common.leg_length / leg)


def source_feet(points: np.ndarray, common) -> np.ndarray:
    """Each ankle and ball of the foot relative to its hip joint ``[F, 4, 3]`` of file points."""
    index = common.skeleton.names.index
    return np.stack([points[:, index(f)] - points[:, index(h)] for f, h in FEET], axis=1)


def step_gaps(a: dict, b: dict) -> np.ndarray:
    """``|a - b|`` of both legs' step lengths over the windows two clips' factors have in common."""
    w = min(len(a["step_left"]), len(b["step_left"]))
    return np.abs(np.concatenate([a[s][:w] - b[s][:w] for s in ("step_left", "step_right")]))


def features_of(motion, rig, common, settings, fcfg: FeatureConfig, clip: str) -> np.ndarray:
    out, _ = rt.retarget(motion, rig, common, settings, clip)
    positions = global_positions(out)
    roles = lf.JointRoles.from_names(common_skeleton().names, fcfg.roles)
    return lf.features(positions, out.fps, roles, fcfg.facing_sigma_s, fcfg.ground_percentile)[0]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--clips", nargs="*", help="clip names (default: every clip on both rigs)")
    parser.add_argument("--bandai", type=int, default=40, help="Bandai walks for --save / --baseline")
    parser.add_argument("--save", type=Path, help="store every clip's features here (npz)")
    parser.add_argument("--baseline", type=Path, help="compare with the features stored by --save")
    parser.add_argument("--per-joint", action="store_true", help="also print each joint's mean distance and offset")
    parser.add_argument("--flexion", action="store_true",
                        help="also compare the two files' own knee and elbow flexion (no retarget): where the "
                        "files disagree, the motion itself differs")
    parser.add_argument("overrides", nargs="*", help="configuration overrides, e.g. retarget.ik.arms=false")
    parser.add_argument("--agree", type=float, default=0.9,
                        help="least correlation of the two files' knee flexion for a clip to count as the same motion")
    parser.add_argument("--odd-bind", action="store_true",
                        help="also the Motionbuilder clips on a +Y-bone, root-on-hip-line, mixed-order, "
                        "partly Z-up rig")
    args = parser.parse_args()
    params = compose(["data=cmu_bandai", *args.overrides])
    both = compose(["data=cmu_daz", *args.overrides])
    params["data"]["sources"].update(both["data"]["sources"])
    common = rt.common_skeleton(params["skeleton"])
    settings = rt.RetargetSettings.from_config(params["retarget"])
    fcfg = FeatureConfig.from_config(params["features"])
    tpose = tpose_settings(params["ingest"])
    fps = float(params["resample"]["fps"])
    (mb_src, mb_root), (dz_src, dz_root) = source(params, "cmu"), source(params, "cmu_daz")
    names = args.clips or sorted(p.stem for p in dz_root.glob("*.bvh") if (mb_root / p.name).is_file())

    saved: dict[str, np.ndarray] = {}
    distances, offsets, steps, turns, reports = [], [], [], [], {"cmu": [], "cmu_daz": []}
    flexion_gaps: dict[str, list] = {}
    agreement, feet_gaps, source_steps = [], [], []
    rigs = {key: rt.load_rig(rig, common) for key, rig in RIGS.items() if key != "bandai"}
    started = time.perf_counter()
    for name in names:
        mb, mb_drop = read_clip(mb_root / f"{name}.bvh", mb_src, tpose)
        dz, dz_drop = read_clip(dz_root / f"{name}.bvh", dz_src, tpose)
        # File frame i of the CMU file is frame i + offset of the Daz-style file.
        offset = (dz.num_frames + dz_drop) - (mb.num_frames + mb_drop)
        start = max(mb_drop + offset, dz_drop)
        mb = mb.frames(start - offset - mb_drop)
        dz = dz.frames(start - dz_drop)
        n = min(mb.num_frames, dz.num_frames)
        results = {}
        for key, motion in (("cmu", mb.frames(0, n)), ("cmu_daz", dz.frames(0, n))):
            feats, factors, report = retarget_features(resample(motion, fps), RIGS[key], common, settings, fcfg, name)
            results[key] = (feats, factors)
            reports[key].append(report)
            saved[f"{key}/{name}"] = feats
        pair = {"cmu": resample(mb.frames(0, n), fps), "cmu_daz": resample(dz.frames(0, n), fps)}
        (mb_pts, mb_bind), (dz_pts, dz_bind) = (file_points(m, rigs[key], common) for key, m in pair.items())
        mb_flex, dz_flex = flexions(mb_pts, mb_bind, common), flexions(dz_pts, dz_bind, common)
        agreement.append(flexion_agreement(mb_flex["knee"], dz_flex["knee"]))
        if args.flexion:
            for joint in FLEXIONS:
                flexion_gaps.setdefault(joint, []).append((mb_flex[joint] - dz_flex[joint]).ravel())
        mb_pts, dz_pts = scaled_to_common_leg(mb_pts, common), scaled_to_common_leg(dz_pts, common)
        feet_gaps.append(np.linalg.norm(source_feet(dz_pts, common) - source_feet(mb_pts, common), axis=-1))
        mb_k, dz_k = (clip_windows(ClipInput("bench", name, "s", p, fps), fcfg)[2] for p in (mb_pts, dz_pts))
        source_steps.append(step_gaps(mb_k, dz_k))
        (fa, ka), (fb, kb) = results["cmu"], results["cmu_daz"]
        distances.append(joint_distances(fa, fb))
        offsets.append(joint_offsets(fa, fb))
        w = min(len(ka["step_left"]), len(kb["step_left"]))
        steps.append(step_gaps(ka, kb))
        turns.append(np.abs(ka["turning_deg"][:w] - kb["turning_deg"][:w]))
    seconds = time.perf_counter() - started

    bandai_files = sorted(Path(source(params, "bandai")[1]).glob("dataset-*_walk*.bvh"))
    bandai_src = source(params, "bandai")[0]
    if args.save or args.baseline:
        # Each CMU clip as ingest gives it (its own T-pose dropped), for comparing versions of the code.
        for name in names:
            motion, _ = read_clip(mb_root / f"{name}.bvh", mb_src, tpose)
            saved[f"cmu_alone/{name}"] = retarget_features(resample(motion, fps), RIGS["cmu"], common, settings,
                                                           fcfg, name)[0]
        for path in bandai_files[:: max(1, len(bandai_files) // max(args.bandai, 1))][: args.bandai]:
            motion, _ = read_clip(path, bandai_src, tpose)
            feats, _, report = retarget_features(resample(motion, fps), "bandai", common, settings, fcfg, path.stem)
            saved[f"bandai/{path.stem}"] = feats
            reports.setdefault("bandai", []).append(report)

    d = np.concatenate(distances)
    agree = [i for i, r in enumerate(agreement) if r >= args.agree]
    print(f"{len(names)} clips on both rigs, {len(d)} frames at {fps:g} fps; "
          f"retarget + features of both in {seconds:.1f} s")
    differ = [f"{names[i]} (r {r:.2f})" for i, r in enumerate(agreement) if r < args.agree]
    print(f"files that hold different motion (knee flexion r < {args.agree:g}): {', '.join(differ) or 'none'}")
    kept = [offsets[i] for i in agree]
    print_table("Motionbuilder vs Daz-style rig, body-local joint positions", {
        f"all {len(names)} clips": group_table(d),
        f"{len(agree)} clips, files agree": group_table(np.concatenate([distances[i] for i in agree])),
        "  minus a constant per joint": group_table(without_constant(kept, per_clip=False)),
        "  minus a constant per joint, clip": group_table(without_constant(kept, per_clip=True)),
    })
    source_gap = np.concatenate([feet_gaps[i] for i in agree])
    feet_joints = [common_skeleton().index(foot) for foot, _ in FEET]
    retargeted = np.concatenate([distances[i][:, feet_joints] for i in agree])
    print(f"the files' own feet (ankles, balls) relative to their hips ({len(agree)} clips, scaled to the common leg): "
          f"{100 * source_gap.mean():.2f} / {100 * np.percentile(source_gap, 95):.2f} cm apart "
          f"(the retargeted feet: {100 * retargeted.mean():.2f} / {100 * np.percentile(retargeted, 95):.2f}); "
          f"over 4 cm apart: {np.mean(source_gap > 0.04):.0%} of the files' feet, {np.mean(retargeted > 0.04):.0%} "
          f"of the retargeted feet")
    if args.per_joint:
        o = np.concatenate(offsets)
        print("\nper joint, Daz-style minus Motionbuilder (cm): mean distance; mean offset x (left) y (up) z (forward)")
        for j, name in enumerate(common_skeleton().names):
            x, y, z = 100 * o[:, j].mean(axis=0)
            print(f"  {name:16s} {100 * d[:, j].mean():6.2f}   {x:+6.2f} {y:+6.2f} {z:+6.2f}")
    for label, rows in ((f"all {len(names)} clips", range(len(names))), (f"{len(agree)} clips, files agree", agree)):
        s, t = np.concatenate([steps[i] for i in rows]), np.concatenate([turns[i] for i in rows])
        print(f"\n{label}: step length per window |cmu - cmu_daz|: mean {100 * s.mean():.2f} cm, "
              f"p95 {100 * np.percentile(s, 95):.2f} cm, max {100 * s.max():.2f} cm ({len(s)} window-legs)")
        print(f"{label}: turning per window |cmu - cmu_daz|: mean {t.mean():.2f}°, p95 {np.percentile(t, 95):.2f}°, "
              f"max {t.max():.2f}°")
    s = np.concatenate([source_steps[i] for i in agree])
    print(f"the files' own step lengths ({len(agree)} clips, measured on their own joints scaled to the common leg): "
          f"mean {100 * s.mean():.2f} cm, p95 {100 * np.percentile(s, 95):.2f} cm apart")
    if flexion_gaps:
        print("\nthe files' own flexion, Motionbuilder minus Daz-style, relative to each bind (deg, both sides):")
        for joint, gaps in flexion_gaps.items():
            g = np.concatenate(gaps)
            print(f"  {joint:6s} mean {g.mean():+.2f}, |gap| mean {np.abs(g).mean():.2f}, "
                  f"p95 {np.percentile(np.abs(g), 95):.2f}")
    worst = sorted(zip(names, [x.mean() for x in distances], strict=True), key=lambda x: -x[1])[:5]
    print("worst clips (mean cm): " + ", ".join(f"{c} {100 * m:.1f}" for c, m in worst))
    print("\nretarget report, mean over clips:")
    for key, rows in reports.items():
        print(f"  {key:8s} ({len(rows)} clips): {report_means(rows)}")
    if args.odd_bind:
        odd_bind_rows(names, mb_root, mb_src, tpose, fps, common, settings, fcfg)
    if args.save:
        np.savez(args.save, **saved)
        print(f"\nfeatures saved to {args.save}")
    if args.baseline:
        base = np.load(args.baseline)
        rows = {}
        for rig in ("cmu_alone", "cmu_daz", "bandai"):
            keys = [k for k in saved if k.startswith(f"{rig}/") and k in base.files]
            if keys:
                rows[f"{rig} now vs baseline ({len(keys)})"] = group_table(
                    np.concatenate([joint_distances(saved[k], base[k]) for k in keys])
                )
        print_table(f"this run vs {args.baseline}", rows)


if __name__ == "__main__":
    main()
