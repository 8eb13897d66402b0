"""The composed configuration of ``conf/`` for tests: config objects are built from the real sections (a
test varies what it needs with ``dataclasses.replace`` or a dict update), never from partial dicts."""

from __future__ import annotations

import copy
import functools

from walkvae.config import compose, section


@functools.lru_cache(maxsize=1)
def _composed() -> dict:
    return compose()


def composed() -> dict:
    """A fresh copy of the whole composed configuration (``python -m walkvae.config``'s ``params.yaml``)."""
    return copy.deepcopy(_composed())


def conf_section(dotted: str):
    """A fresh copy of one section of the composed configuration, e.g. ``"analysis.evaluate.claims"``."""
    return copy.deepcopy(section(_composed(), dotted))


def app_settings(**changes):
    """The app's :class:`~walkvae.app.server.AppSettings` from the composed ``app`` and ``synthesis``
    sections, ``changes`` replaced. Without a ``skeleton`` change it has none: the test doubles' walker
    (tests/synthesis_doubles.py) is not on the common skeleton's bone lengths, so nothing is projected."""
    import dataclasses

    from walkvae.app.server import AppSettings

    params = {**composed(), "skeleton": None}
    return dataclasses.replace(AppSettings.from_params(params), **changes)
