"""Reading one ``conf/`` section strictly: every key it must have, none it must not.

A leaf module (no walkvae import but :mod:`walkvae.errors`), so that the pure packages (``motion/``,
``features/``) read their sections without importing :mod:`walkvae.config`, which locates the project.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping
from dataclasses import fields

from walkvae.errors import WalkvaeError


class ParamsError(WalkvaeError, ValueError):
    """A configuration value that no stage can use (the message names the key)."""


def strict_section(cfg, keys: Iterable[str], where: str, optional: Mapping | None = None) -> dict:
    """``cfg`` as a dict holding exactly ``keys``, or a :class:`ParamsError` naming the dotted key path.

    ``cfg`` must be a mapping; a key it has beyond ``keys`` is refused (a typo would otherwise fall back to
    a default in silence), and so is one of ``keys`` it lacks (``conf/`` spells out every value). Only the
    keys of ``optional`` may be absent: they get its values, which are then the one documented default.
    """
    keys = tuple(keys)
    if not isinstance(cfg, Mapping):
        got = "null" if cfg is None else type(cfg).__name__
        raise ParamsError(f"{where}: expected a mapping of {', '.join(keys)}, got {got}")
    optional = dict(optional or {})
    known = [*keys, *(k for k in optional if k not in keys)]
    unknown = [str(k) for k in cfg if k not in known]
    missing = [k for k in keys if k not in cfg and k not in optional]
    if unknown:
        also = f"; missing {', '.join(f'{where}.{k}' for k in missing)}" if missing else ""
        raise ParamsError(f"{', '.join(f'{where}.{k}' for k in unknown)}: unknown key{'s' if len(unknown) > 1 else ''}"
                          f" (known: {', '.join(known)}){also}")
    if missing:
        raise ParamsError(f"{', '.join(f'{where}.{k}' for k in missing)}: missing (every key is set in conf/; "
                          "regenerate params.yaml with `python -m walkvae.config`)")
    return {**optional, **cfg}


def field_names(cls, *filled_in: str) -> tuple[str, ...]:
    """The keys of the section a config dataclass ``cls`` is read from: its field names, less those its
    reader fills in from elsewhere (``filled_in``, e.g. a seed or a name given by the caller)."""
    return tuple(f.name for f in fields(cls) if f.name not in filled_in)
