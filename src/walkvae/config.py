"""Configuration: Hydra composes ``conf/``; ``params.yaml`` is that composition, for DVC.

``conf/`` is the one source of truth. ``python -m walkvae.config`` rewrites ``params.yaml`` from it
(DVC does the same on ``dvc exp run -S key=value``), and ``python -m walkvae.config --check`` fails when
``params.yaml`` is stale. Stage scripts read ``params.yaml`` through :func:`load_params`.

No configuration value is NaN or infinite: :func:`compose`, :func:`load_params` and training's own Hydra
entry refuse one with a :class:`ParamsError` naming its key (a NaN slips through every ``x < 0`` check:
``train.beta.max=nan`` trained to "FINISHED" with NaN weights).

The project root is :func:`walkvae.project.project_root` (``$WALKVAE_PROJECT_ROOT``, else the current
directory when it is a walkvae project, else the checkout this package lives in), found once at import.
"""

from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path

import yaml

from walkvae.project import project_root
from walkvae.sections import ParamsError


def non_finite_keys(tree, prefix: str = "") -> list[tuple[str, float]]:
    """``(dotted key, value)`` of every NaN or infinite number in a nested dict/list (``a.b[2]``)."""
    if isinstance(tree, dict):
        return [hit for key, value in tree.items() for hit in non_finite_keys(value, f"{prefix}{key}.")]
    if isinstance(tree, list | tuple):
        return [hit for i, value in enumerate(tree) for hit in non_finite_keys(value, f"{prefix.rstrip('.')}[{i}].")]
    if isinstance(tree, float) and not math.isfinite(tree):
        return [(prefix.rstrip("."), tree)]
    return []


def check_finite(params: dict, where: str) -> dict:
    """``params``, or a :class:`ParamsError` naming the first NaN or infinite value (and how many there are)."""
    bad = non_finite_keys(params)
    if bad:
        key, value = bad[0]
        more = f" (and {len(bad) - 1} more)" if len(bad) > 1 else ""
        raise ParamsError(f"{where}: {key} = {value!r} is not a finite number{more}; no setting may be NaN or "
                          "infinite")
    return params


PROJECT_ROOT = project_root()
CONF_DIR = PROJECT_ROOT / "conf"
PARAMS_FILE = PROJECT_ROOT / "params.yaml"
HEADER = "# Generated from conf/ by `python -m walkvae.config` (or dvc exp run -S). Do not edit by hand.\n"


def compose(overrides: list[str] | None = None, config_name: str = "config") -> dict:
    """The composed configuration as a plain dict (interpolations resolved)."""
    from hydra import compose as hydra_compose
    from hydra import initialize_config_dir
    from omegaconf import OmegaConf

    with initialize_config_dir(config_dir=str(CONF_DIR), version_base="1.3"):
        cfg = hydra_compose(config_name=config_name, overrides=list(overrides or []))
    where = f"{CONF_DIR.name}/" + (f" with {' '.join(overrides)}" if overrides else "")
    return check_finite(OmegaConf.to_container(cfg, resolve=True), where)


def params_text(params: dict) -> str:
    return HEADER + yaml.safe_dump(params, sort_keys=False)


#: PyYAML's safe loader on libyaml's C parser where PyYAML was built with it (the same documents, the
#: same Python objects: only the scanning and parsing move to C, ten times faster on params.yaml)
SAFE_LOADER = getattr(yaml, "CSafeLoader", yaml.SafeLoader)


def load_params(path: str | Path = PARAMS_FILE) -> dict:
    with open(path) as fh:
        return check_finite(yaml.load(fh, Loader=SAFE_LOADER), str(path))


def section(params: dict, dotted: str):
    """``params['a']['b']`` for ``'a.b'``, with an error naming the missing key."""
    node = params
    for part in dotted.split("."):
        if not isinstance(node, dict) or part not in node:
            raise KeyError(f"params.yaml has no key {dotted!r} (missing {part!r}); regenerate it from conf/")
        node = node[part]
    return node


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--check", action="store_true", help="fail if params.yaml differs from conf/")
    parser.add_argument("overrides", nargs="*", help="Hydra overrides, e.g. resample.fps=30")
    args = parser.parse_args(argv)
    from hydra.errors import HydraException

    try:
        text = params_text(compose(args.overrides))
    except (ParamsError, HydraException) as err:  # a NaN, or an override of a key conf/ does not have
        print(f"walkvae.config: {' '.join(str(err).split())}", file=sys.stderr)
        return 2
    if args.check:
        current = PARAMS_FILE.read_text() if PARAMS_FILE.exists() else ""
        if yaml.safe_load(current) != yaml.safe_load(text):
            print("params.yaml is stale: run `python -m walkvae.config` to regenerate it from conf/", file=sys.stderr)
            return 1
        return 0
    from walkvae.files import atomic_write_text

    atomic_write_text(PARAMS_FILE, text)
    return 0


if __name__ == "__main__":
    sys.exit(main())
