"""The ``walkvae`` command.

    walkvae app --model models/vae                 # the slider app on http://127.0.0.1:8765
    walkvae app --model models:/walkvae@pipeline   # the Model Registry's model (or models:/walkvae/<version>)
    walkvae app --model runs:/<run id>/model       # a training run's model (also --run-id <run id>)
    walkvae rig draft FILE.bvh [--name N]          # a draft conf/rig/<N>.yaml from the file's joint names
    walkvae rig check RIG [--source S | FILES...] [--clips N]   # a rig map's quality on a few clips
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from walkvae.config import PARAMS_FILE, ParamsError, compose, load_params
from walkvae.errors import WalkvaeError


def project_params() -> dict:
    """``params.yaml`` if there is one, else the composition of ``conf/``."""
    return load_params() if PARAMS_FILE.is_file() else compose()


def default_tracking_uri(params: dict) -> str:
    """``train.mlflow.tracking_uri``, else ``$MLFLOW_TRACKING_URI``, else the project's sqlite db."""
    from walkvae.tracking import tracking_uri

    return tracking_uri(params["train"]["mlflow"]["tracking_uri"])  # conf/train/default.yaml sets it (null or a URI)


def run_app(args: argparse.Namespace) -> int:
    from walkvae.app.server import AppSettings, serve, with_bind_host
    from walkvae.models import directory
    from walkvae.synthesis.decode import load_synthesizer

    params = project_params()
    try:  # every app and synthesis key, strictly, before any is read here
        AppSettings.from_params(params)
    except (ValueError, TypeError) as err:
        print(f"walkvae app: {err}", file=sys.stderr)
        return 2
    syn, app = params["synthesis"], dict(params["app"])
    model = f"runs:/{args.run_id}/model" if args.run_id else args.model or app["model_dir"]
    try:  # a model URI: its training run's model directory, downloaded
        model_dir = directory.resolve(model, args.tracking_uri or default_tracking_uri(params))
    except (LookupError, OSError) as err:
        print(f"walkvae app: {err}", file=sys.stderr)  # the message names the URI
        return 2
    host = args.host or app["host"]
    port = int(args.port or app["port"])
    for key in ("workers", "http", "loop"):
        if getattr(args, key) is not None:
            app[key] = getattr(args, key)
    app_params = {"synthesis": syn, "app": app, "skeleton": params["skeleton"]}
    metrics = args.metrics or app["metrics"]
    worker = {"model_dir": str(model_dir), "metrics": metrics, "params": app_params}
    try:
        settings = AppSettings.from_params(app_params)
        app["allowed_hosts"] = list(with_bind_host(settings.allowed_hosts, host))  # the address served on
        settings = AppSettings.from_params(app_params)
        worker.update(fps=settings.fps, threads=settings.torch_threads)
        synth = load_synthesizer(model_dir, fps=settings.fps, threads=settings.torch_threads, metrics=metrics)
    except (FileNotFoundError, ValueError, TypeError) as err:
        print(f"walkvae app: {err}", file=sys.stderr)
        return 2
    workers = f", {settings.workers} workers" if settings.workers > 1 else ""
    shown = model_dir if model == str(model_dir) else f"{model} ({model_dir})"
    print(f"walkvae app: model {shown} -> open http://{host}:{port}/ (Ctrl-C to stop{workers})", flush=True)
    try:
        serve(synth, settings, host=host, port=port, worker_spec=worker)
    except WalkvaeError as err:  # the port cannot be bound, or a worker cannot start
        print(f"walkvae app: {err}", file=sys.stderr)
        return 2
    return 0


def run_rig_draft(args: argparse.Namespace) -> int:
    from walkvae.config import PROJECT_ROOT
    from walkvae.files import atomic_write_text
    from walkvae.motion import retarget as rt
    from walkvae.motion.bvh import BVHError, read_bvh
    from walkvae.motion.fk import motion_fk
    from walkvae.motion.retarget import RetargetError, bind_points, common_skeleton, rig_from_config
    from walkvae.motion.rig_draft import bind_rest_directions, draft_map, format_map, no_pose_bind, upright_tpose

    path = Path(args.file)
    name = args.name or (Path(args.out).stem if args.out else path.resolve().parent.name)
    out = Path(args.out) if args.out else PROJECT_ROOT / "conf" / "rig" / f"{name}.yaml"
    if out.exists() and not args.force:
        print(f"walkvae rig draft: {out} exists; pass --force to overwrite it", file=sys.stderr)
        return 2
    try:
        motion = read_bvh(path)
        skeleton = motion.skeleton
        common = common_skeleton(project_params()["skeleton"])
    except (BVHError, RetargetError, KeyError) as err:
        print(f"walkvae rig draft: {err}", file=sys.stderr)
        return 2
    draft = draft_map(skeleton, common.skeleton.names)
    rest, not_tpose, no_pose, up = None, None, None, None
    if not draft.missing:
        rig = rig_from_config(name, {"joints": draft.joints}, common)
        points = bind_points(skeleton, rig, common)
        not_tpose = upright_tpose(points)
        no_pose = no_pose_bind(points)
        rest = None if not_tpose else bind_rest_directions(points, common.skeleton)
        if motion.num_frames:
            moving = rt.source_points(*motion_fk(motion), rt.bind_map(rig, skeleton, common))
            up = rt.axis_name(rt.detect_up(moving, common.skeleton))
            up = None if up == "+y" else up
    atomic_write_text(out, format_map(draft, name, path.name, skeleton.names, rest, not_tpose, no_pose, up))
    todo = f"; TODO: {', '.join(draft.missing)}" if draft.missing else ""
    print(f"walkvae rig draft: {out}: {len(draft.joints)}/{len(common.skeleton.names)} common joints mapped{todo}")
    return 0


def find_source(source: str | None, rig: str) -> tuple[str, dict] | None:
    """A data source of ``conf/data/*.yaml`` (resolved): the one named ``source``, else the first that uses
    ``rig``; ``None`` when there is none. A named source that is not there is a ``ValueError``."""
    import yaml

    from walkvae.config import CONF_DIR, compose

    known = {}
    for path in sorted((CONF_DIR / "data").glob("*.yaml")):
        raw = (yaml.safe_load(path.read_text()) or {}).get("data") or {}
        for name, cfg in (raw.get("sources") or {}).items():
            known.setdefault(name, (path.stem, (cfg or {}).get("rig")))
    if source is not None and source not in known:
        raise ValueError(f"--source {source}: no such source in conf/data/*.yaml (known: {', '.join(sorted(known))})")
    name = source or next((n for n, (_, r) in known.items() if r == rig), None)
    if name is None:
        return None
    return name, compose([f"data={known[name][0]}"])["data"]["sources"][name]


#: The source of ``walkvae rig check FILES --unit-scale U`` when no source in conf/data uses the rig: the
#: files as given, frame rate from their headers, a T-pose in frame 0 detected.
FILES_SOURCE = {"root": ".", "glob": "*.bvh", "rig": "", "fps": None, "tpose": "auto", "index": None,
                "categories": None, "clips": None, "subject_pattern": None, "category_pattern": None}  # fmt: skip


def run_rig_check(args: argparse.Namespace) -> int:
    import yaml

    from walkvae.config import CONF_DIR, PROJECT_ROOT, compose
    from walkvae.data.ingest import Source, SourceConfigError, select_files, tpose_settings
    from walkvae.motion import retarget as rt
    from walkvae.motion.rig_check import CheckSettings, format_figures
    from walkvae.stages.retarget import check_files

    def fail(message: str) -> int:
        print(f"walkvae rig check: {message}", file=sys.stderr)
        return 2

    if args.clips < 1:
        return fail(f"--clips {args.clips}: must be at least 1")
    params = compose()
    try:
        common = rt.common_skeleton(params["skeleton"])
        checks = CheckSettings.from_config(params["retarget"]["checks"])
        path = Path(args.rig)
        if args.rig.endswith((".yaml", ".yml")):
            if not path.is_file():
                return fail(f"{path}: no such rig file")
            rig_name, rig = path.stem, rt.rig_from_config(path.stem, yaml.safe_load(path.read_text()), common)
        else:
            rig_name, rig = args.rig, rt.load_rig(args.rig, common, rig_dir=CONF_DIR / "rig")
        found = find_source(args.source, rig_name)
    except (rt.RetargetError, ValueError, yaml.YAMLError) as err:
        return fail(str(err))
    if found is None and (not args.files or args.unit_scale is None):
        return fail(f"no source in conf/data uses rig {rig_name!r}: give --source, or FILES with --unit-scale")
    name, cfg = found or ("files", {**FILES_SOURCE, "unit_scale": args.unit_scale})
    if args.unit_scale is not None:
        cfg = {**cfg, "unit_scale": args.unit_scale}
    try:
        source = Source.from_config(name, cfg, PROJECT_ROOT)
        files = [Path(f) for f in args.files] if args.files else select_files(source).selected
    except (SourceConfigError, ParamsError) as err:
        return fail(str(err))
    missing = [str(f) for f in files if not f.is_file()]
    if missing:
        return fail(f"{missing[0]}: no such file")
    files = files[: args.clips]
    if not files:
        return fail(f"source {name!r}: no BVH files selected under {source.root}")
    settings = rt.RetargetSettings.from_config(params["retarget"])
    tpose = tpose_settings(params["ingest"])
    results = check_files(files, source, rig, common, settings, tpose, float(params["resample"]["fps"]), checks)
    print(f"walkvae rig check {rig_name}: {len(files)} clip(s) of source {name} (unit_scale {source.unit_scale:g}), "
          "thresholds retarget.checks")
    for r in results:
        print(f"  {r.clip} ({r.frames} frames): {format_figures(r.figures)}" if r.figures else f"  {r.clip}:")
        for w in r.warnings:
            print(f"    warning: {w}")
    flagged = sum(bool(r.warnings) for r in results)
    total = sum(len(r.warnings) for r in results)
    print(f"walkvae rig check {rig_name}: " + (f"{total} warning(s) in {flagged} of {len(results)} clip(s)"
                                              if total else "no warnings"))
    return 1 if total else 0


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="walkvae", description=__doc__.splitlines()[0])
    sub = parser.add_subparsers(dest="command", required=True)
    app = sub.add_parser("app", help="serve the slider app in the browser")
    app.add_argument("--model", help="trained model directory or MLflow model URI (models:/walkvae@pipeline, "
                     "runs:/<run id>/model; default: app.model_dir, models/vae)")
    app.add_argument("--run-id", help="load the model directory logged by this MLflow run instead")
    app.add_argument("--tracking-uri", help="MLflow tracking URI (default: train.mlflow.tracking_uri or sqlite)")
    app.add_argument("--metrics", help="an evaluation's metrics.json: measured slider labels (default: app.metrics)")
    app.add_argument("--host", help="bind address (default: app.host, 127.0.0.1)")
    app.add_argument("--port", type=int, help="TCP port (default: app.port)")
    app.add_argument("--workers", type=int, help="server processes, each with the model (default: app.workers, 1)")
    app.add_argument("--http", help="HTTP parser: httptools or h11 (default: app.http)")
    app.add_argument("--loop", help="event loop: uvloop or asyncio (default: app.loop)")
    app.set_defaults(func=run_app)
    rig = sub.add_parser("rig", help="draft and check rig maps (conf/rig/<rig>.yaml)")
    rig_sub = rig.add_subparsers(dest="rig_command", required=True)
    draft = rig_sub.add_parser("draft", help="write a draft rig map from a BVH file's joint names")
    draft.add_argument("file", help="a BVH file of the rig")
    draft.add_argument("--name", help="rig name (default: --out's file name, else the BVH file's folder name)")
    draft.add_argument("--out", help="output yaml (default: conf/rig/<name>.yaml)")
    draft.add_argument("--force", action="store_true", help="overwrite an existing output file")
    draft.set_defaults(func=run_rig_draft)
    check = rig_sub.add_parser("check", help="retarget a few clips with a rig map and report its quality")
    check.add_argument("rig", help="rig name (conf/rig/<rig>.yaml) or a rig yaml file")
    check.add_argument("files", nargs="*", help="BVH files to check (default: the source's files)")
    check.add_argument("--source", help="data source (conf/data) whose files, unit scale and T-pose setting to use "
                       "(default: the first source using the rig)")
    check.add_argument("--clips", type=int, default=3, help="check this many clips (default 3)")
    check.add_argument("--unit-scale", type=float, help="metres per file unit (default: the source's unit_scale)")
    check.set_defaults(func=run_rig_check)
    args = parser.parse_args(argv)
    return args.func(args)


if __name__ == "__main__":
    sys.exit(main())
