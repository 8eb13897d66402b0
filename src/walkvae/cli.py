"""The ``walkvae`` command.

    walkvae app --model models/vae                 # the slider app on http://127.0.0.1:8765
    walkvae app --model models:/walkvae@pipeline   # the Model Registry's model (or models:/walkvae/<version>)
    walkvae app --model runs:/<run id>/model       # a training run's model (also --run-id <run id>)
"""

from __future__ import annotations

import argparse
import sys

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
    from walkvae.synthesis.decode import load_synthesizer, resolve_model_dir

    params = project_params()
    syn, app = params.get("synthesis") or {}, dict(params.get("app") or {})
    model = f"runs:/{args.run_id}/model" if args.run_id else args.model or app.get("model_dir", "models/vae")
    try:  # a model URI: its training run's model directory, downloaded
        model_dir = resolve_model_dir(model, args.tracking_uri or default_tracking_uri(params))
    except (LookupError, OSError) as err:
        print(f"walkvae app: {err}", file=sys.stderr)  # the message names the URI
        return 2
    host = args.host or app.get("host", "127.0.0.1")
    port = int(args.port or app.get("port", 8765))
    if args.workers is not None:
        app["workers"] = args.workers
    app_params = {"synthesis": syn, "app": app, "skeleton": params.get("skeleton")}
    worker = {"model_dir": str(model_dir), "params": app_params}
    try:
        settings = AppSettings.from_params(app_params)
        app["allowed_hosts"] = list(with_bind_host(settings.allowed_hosts, host))  # the address served on
        settings = AppSettings.from_params(app_params)
        worker.update(fps=settings.fps, threads=settings.torch_threads)
        synth = load_synthesizer(model_dir, fps=settings.fps, threads=settings.torch_threads)
    except (FileNotFoundError, ValueError, TypeError) as err:
        print(f"walkvae app: {err}", file=sys.stderr)
        return 2
    workers = f", {settings.workers} workers" if settings.workers > 1 else ""
    shown = model_dir if model == str(model_dir) else f"{model} ({model_dir})"
    print(f"walkvae app: model {shown} -> open http://{host}:{port}/ (Ctrl-C to stop{workers})", flush=True)
    serve(synth, settings, host=host, port=port, worker_spec=worker)
    return 0


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="walkvae", description=__doc__.splitlines()[0])
    sub = parser.add_subparsers(dest="command", required=True)
    app = sub.add_parser("app", help="serve the slider app in the browser")
    app.add_argument("--model", help="trained model directory or MLflow model URI (models:/walkvae@pipeline, "
                     "runs:/<run id>/model; default: app.model_dir, models/vae)")
    app.add_argument("--run-id", help="load the model directory logged by this MLflow run instead")
    app.add_argument("--tracking-uri", help="MLflow tracking URI (default: train.mlflow.tracking_uri or sqlite)")
    app.add_argument("--host", help="bind address (default: app.host, 127.0.0.1)")
    app.add_argument("--port", type=int, help="TCP port (default: app.port)")
    app.add_argument("--workers", type=int, help="server processes, each with the model (default: app.workers, 1)")
    app.set_defaults(func=run_app)
    args = parser.parse_args(argv)
    return args.func(args)


if __name__ == "__main__":
    sys.exit(main())
