"""The ``walkvae`` command.

    walkvae app --model models/vae          # the slider app on http://127.0.0.1:8765
    walkvae app --run-id <MLflow run id>    # the same, from a run's logged model directory
    walkvae rig draft FILE.bvh [--name N]   # a draft conf/rig/<N>.yaml from the file's joint names
    walkvae rig check RIG [--source S | FILES...] [--clips N]   # a rig map's quality on a few clips
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from walkvae.config import PARAMS_FILE, compose, load_params


def project_params() -> dict:
    """``params.yaml`` if there is one, else the composition of ``conf/``."""
    return load_params() if PARAMS_FILE.is_file() else compose()


def default_tracking_uri(params: dict) -> str:
    """``train.mlflow.tracking_uri``, else ``$MLFLOW_TRACKING_URI``, else the project's sqlite db."""
    from walkvae.tracking import tracking_uri

    return tracking_uri(((params.get("train") or {}).get("mlflow") or {}).get("tracking_uri"))


def run_app(args: argparse.Namespace) -> int:
    from walkvae.app.server import AppSettings, serve, with_bind_host
    from walkvae.synthesis.decode import download_mlflow_model, load_synthesizer

    params = project_params()
    syn, app = params.get("synthesis") or {}, dict(params.get("app") or {})
    model_dir = args.model or app.get("model_dir", "models/vae")
    if args.run_id:
        model_dir = download_mlflow_model(args.run_id, args.tracking_uri or default_tracking_uri(params))
    host = args.host or app.get("host", "127.0.0.1")
    port = int(args.port or app.get("port", 8765))
    if args.workers is not None:
        app["workers"] = args.workers
    app_params = {"synthesis": syn, "app": app, "skeleton": params.get("skeleton")}
    worker = {"model_dir": str(model_dir), "stats": args.stats or syn.get("stats"), "params": app_params}
    try:
        settings = AppSettings.from_params(app_params)
        app["allowed_hosts"] = list(with_bind_host(settings.allowed_hosts, host))  # the address served on
        settings = AppSettings.from_params(app_params)
        worker.update(fps=settings.fps, threads=settings.torch_threads)
        synth = load_synthesizer(model_dir, stats=worker["stats"], fps=settings.fps, threads=settings.torch_threads)
    except (FileNotFoundError, ValueError, TypeError) as err:
        print(f"walkvae app: {err}", file=sys.stderr)
        return 2
    workers = f", {settings.workers} workers" if settings.workers > 1 else ""
    print(f"walkvae app: model {model_dir} -> open http://{host}:{port}/ (Ctrl-C to stop{workers})", flush=True)
    serve(synth, settings, host=host, port=port, worker_spec=worker)
    return 0


def run_rig_draft(args: argparse.Namespace) -> int:
    from walkvae.config import PROJECT_ROOT
    from walkvae.io import atomic_write_text
    from walkvae.motion.bvh import BVHError, read_bvh
    from walkvae.motion.retarget import RetargetError, common_skeleton
    from walkvae.motion.rig_draft import draft_map, format_map

    path = Path(args.file)
    name = args.name or (Path(args.out).stem if args.out else path.resolve().parent.name)
    out = Path(args.out) if args.out else PROJECT_ROOT / "conf" / "rig" / f"{name}.yaml"
    if out.exists() and not args.force:
        print(f"walkvae rig draft: {out} exists; pass --force to overwrite it", file=sys.stderr)
        return 2
    try:
        skeleton = read_bvh(path).skeleton
        common = common_skeleton(project_params()["skeleton"])
    except (BVHError, RetargetError, KeyError) as err:
        print(f"walkvae rig draft: {err}", file=sys.stderr)
        return 2
    draft = draft_map(skeleton, common.skeleton.names)
    atomic_write_text(out, format_map(draft, name, path.name, skeleton.names))
    todo = f"; TODO: {', '.join(draft.missing)}" if draft.missing else ""
    print(f"walkvae rig draft: {out}: {len(draft.joints)}/{len(common.skeleton.names)} common joints mapped{todo}")
    return 0


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="walkvae", description=__doc__.splitlines()[0])
    sub = parser.add_subparsers(dest="command", required=True)
    app = sub.add_parser("app", help="serve the slider app in the browser")
    app.add_argument("--model", help="trained model directory (default: app.model_dir, models/vae)")
    app.add_argument("--run-id", help="load the model directory logged by this MLflow run instead")
    app.add_argument("--tracking-uri", help="MLflow tracking URI (default: train.mlflow.tracking_uri or sqlite)")
    app.add_argument("--stats", help="normaliser stats when the model directory has none (synthesis.stats)")
    app.add_argument("--host", help="bind address (default: app.host, 127.0.0.1)")
    app.add_argument("--port", type=int, help="TCP port (default: app.port)")
    app.add_argument("--workers", type=int, help="server processes, each with the model (default: app.workers, 1)")
    app.set_defaults(func=run_app)
    rig = sub.add_parser("rig", help="draft and check rig maps (conf/rig/<rig>.yaml)")
    rig_sub = rig.add_subparsers(dest="rig_command", required=True)
    draft = rig_sub.add_parser("draft", help="write a draft rig map from a BVH file's joint names")
    draft.add_argument("file", help="a BVH file of the rig")
    draft.add_argument("--name", help="rig name (default: --out's file name, else the BVH file's folder name)")
    draft.add_argument("--out", help="output yaml (default: conf/rig/<name>.yaml)")
    draft.add_argument("--force", action="store_true", help="overwrite an existing output file")
    draft.set_defaults(func=run_rig_draft)
    args = parser.parse_args(argv)
    return args.func(args)


if __name__ == "__main__":
    sys.exit(main())
