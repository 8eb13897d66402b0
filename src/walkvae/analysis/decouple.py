"""Decoupled sliders: fitted sliders re-mixed so that, decoded, each one changes its own factor alone.

A fitted slider (``regression``, ``decoded``) asks for one factor with the others held fixed *in the
encoder's view* of the training windows; what matters to a person is what the decoder does when the slider
moves from a random setting of the others. That is measured here the way the claims measure it: from
``bases`` random settings of the sliders (N(0, 1) clipped to ±``base_range``, another seed than the
evaluation's; a swept slider's own value at 0), one latent direction is swept over ``values``, every
setting decoded and measured by :func:`walkvae.analysis.gait.measure`, and the mean over bases of each
claimed factor's slope against the value, in SDs of the factor over the training windows, is that
direction's *effect*.

The directions measured are the pool: the claimed factor sliders, the other sliders (the stride phase),
and ``helpers`` principal directions of the training means outside the sliders' span (one SD each). Each
factor slider ``k`` becomes the mix ``m_k`` of the pool's latent steps that minimises
``‖m_k E − E_kk e_k‖² + λ‖m_k − e_k‖²`` (``E`` the pool's effects): it keeps its own decoded effect and
loses the others', with the helpers giving a change of one leg alone where the sliders have none (CMU's
step lengths are collinear). The ridge ``λ`` (``ridge`` × the pool's mean squared effect) keeps the mix
near the slider it starts from. ``rounds`` repeats measurement and mix, as the decoder is only locally
linear; every round's result is measured, and the sliders that leak least are kept (the fitted ones
included). The other sliders are left as they are. A latent still reads as the fitted sliders read it
(``readout``: for regression sliders a window's factors in SDs, the encoder's view), since the re-mixed
directions are made for generation and their least-squares coordinates mix the factors.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass, replace

import numpy as np

from walkvae.analysis import claims, gait
from walkvae.analysis.encoding import decode
from walkvae.analysis.pca import Sliders, latent_steps, projection, random_settings, sliders_to_latent, with_steps
from walkvae.sections import field_names, strict_section

SEED_OFFSET = 10_000  # the bases of round r use seed + SEED_OFFSET·(r + 1): never the evaluation's bases


@dataclass(frozen=True)
class DecoupleConfig:
    """``analysis.pca.decouple`` (see ``conf/analysis/default.yaml``)."""

    rounds: int
    bases: int
    values: tuple[float, ...]
    base_range: float
    ridge: float
    helpers: int

    @classmethod
    def from_config(cls, cfg: Mapping) -> DecoupleConfig:
        cfg = strict_section(cfg, field_names(cls), "analysis.pca.decouple")
        out = cls(
            rounds=int(cfg["rounds"]),
            bases=int(cfg["bases"]),
            values=tuple(float(v) for v in cfg["values"]),
            base_range=float(cfg["base_range"]),
            ridge=float(cfg["ridge"]),
            helpers=int(cfg["helpers"]),
        )
        if out.rounds < 0 or out.bases < 2 or out.helpers < 0:
            raise ValueError(f"analysis.pca.decouple: rounds and helpers must be >= 0 and bases >= 2, "
                             f"got {out.rounds}, {out.helpers}, {out.bases}")  # fmt: skip
        if len(out.values) < 3 or list(out.values) != sorted(set(out.values)):
            raise ValueError(f"analysis.pca.decouple.values must be >= 3 ascending distinct values, got {out.values}")
        if not (np.isfinite(out.ridge) and out.ridge >= 0):
            raise ValueError(f"analysis.pca.decouple.ridge must be finite and >= 0, got {out.ridge}")
        return out


def sweep_directions(model, normalizer, body: gait.Body, bases: np.ndarray, steps: np.ndarray, values: np.ndarray,
                     batch_size: int = 512) -> list[dict[str, np.ndarray]]:  # fmt: skip
    """Per latent step ``steps [P, C]`` and its bases ``bases [P, B, C]``: the factors ``{name: [B, V]}``
    decoded at ``bases[p] + v · steps[p]``."""
    out = []
    for base, step in zip(bases, steps, strict=True):
        z = base[:, None, :] + values[None, :, None] * step[None, None, :]
        clips = normalizer.invert(decode(model, z.reshape(-1, z.shape[-1]), batch_size))
        out.append({k: v.reshape(len(base), len(values)) for k, v in gait.measure(clips, body).items()})
    return out


def sweep_bases(sliders: Sliders, settings: np.ndarray, n_directions: int) -> np.ndarray:
    """``[P, B, C]``: the latents of the slider ``settings [B, K]`` as the bases of each of ``n_directions``
    swept directions, with the slider being swept (the first ``K`` directions) at 0, as the claims sweep it."""
    out = []
    for p in range(n_directions):
        own = settings.copy()
        if p < sliders.n_sliders:
            own[:, p] = 0.0
        out.append(sliders_to_latent(sliders, own))
    return np.stack(out)


def base_effects(sweeps: list[Mapping[str, np.ndarray]], values: np.ndarray, factor_sd: np.ndarray,
                 names: tuple[str, ...]) -> np.ndarray:  # fmt: skip
    """``[P, F, B]``: per swept direction (one ``{factor: [B, V]}`` sweep each), factor and base setting,
    the factor's least-squares slope against the value in factor SDs per unit (NaN where the factor is not
    observed often enough along that base's sweep)."""
    values = np.asarray(values, dtype=np.float64)
    return np.stack([np.stack([claims.per_base_slope(values, sweep[name]) / factor_sd[j]
                               for j, name in enumerate(names)]) for sweep in sweeps])  # fmt: skip


def effect_matrix(per_base: np.ndarray) -> np.ndarray:
    """``E [P, F]``: the mean over base settings of :func:`base_effects` (unobserved bases left out; a
    factor observed at no base gives 0)."""
    observed = np.isfinite(per_base)
    total = np.where(observed, per_base, 0.0).sum(axis=2)
    return np.where(observed.any(axis=2), total / np.maximum(observed.sum(axis=2), 1), 0.0)


def mixing(effects: np.ndarray, ridge: float) -> np.ndarray:
    """``M [K, P]`` whose row ``k`` minimises ‖m E − E_kk e_k‖² + λ‖m − e_k‖² for the pool's effects
    ``E [P, K]`` (its first ``K`` rows: the sliders of the ``K`` factors), λ = ridge × mean squared row norm."""
    effects = np.asarray(effects, dtype=np.float64)
    p, k = effects.shape
    if p < k:
        raise ValueError(f"the pool ({p} directions) must hold the {k} factor sliders first")
    lam = ridge * float(np.mean(np.sum(effects**2, axis=1))) + 1e-12  # no effect measured at all: the identity
    target = np.diag(np.diag(effects[:k])) @ effects.T + lam * np.eye(k, p)  # [K, P]
    return np.linalg.solve(effects @ effects.T + lam * np.eye(p), target.T).T


def helper_steps(latents: np.ndarray, steps: np.ndarray, n: int) -> np.ndarray:
    """``[n, C]``: the first ``n`` principal directions of ``latents`` outside the span of ``steps``, each
    as long as one SD of the latents along it (fewer when the complement is smaller)."""
    centred = np.asarray(latents, dtype=np.float64) - latents.mean(axis=0)
    q, _ = np.linalg.qr(np.asarray(steps, dtype=np.float64).T)
    residual = centred - centred @ q @ q.T
    _, sv, vt = np.linalg.svd(residual, full_matrices=False)
    n = min(n, int(np.sum(sv > 1e-9 * max(sv[0], 1e-300))))
    return vt[:n] * (sv[:n] / np.sqrt(len(centred)))[:, None]


def remix(sliders: Sliders, mix: np.ndarray, pool: np.ndarray) -> Sliders:
    """The sliders whose first ``len(mix)`` latent steps are ``mix @ pool`` (the others unchanged)."""
    steps = latent_steps(sliders)
    steps = np.concatenate([mix @ pool, steps[len(mix):]])
    method = sliders.method if sliders.method.endswith("+decoupled") else f"{sliders.method}+decoupled"
    return with_steps(sliders, steps, method)


def leak(effects: np.ndarray) -> float:
    """How much the factor sliders (the first ``K`` rows of ``E``) change the other factors: the squared
    off-diagonal effects over the squared own ones."""
    own = np.diag(effects[: effects.shape[1]])
    return float((np.sum(effects[: effects.shape[1]] ** 2) - np.sum(own**2)) / max(np.sum(own**2), 1e-12))


def decouple(sliders: Sliders, model, normalizer, body: gait.Body, latents: np.ndarray, cfg: DecoupleConfig,
             seed: int, batch_size: int = 512, log: Callable[[str], None] = print) -> Sliders:  # fmt: skip
    """``cfg.rounds`` rounds of measuring the pool (:func:`effect_matrix`) and re-mixing the claimed factor
    sliders of a fitted slider method (:func:`mixing`); ``latents`` (the training means) give the helpers.
    The result of the last round is measured too, and the sliders that leaked least (:func:`leak`) of the
    fitted ones and every round's are returned, with their measured own effect per unit (``effect_per_unit``,
    in the factors' units): a mix predicted linearly can overshoot."""
    names = gait.CLAIMED_FACTORS
    k = len(names)
    if tuple(sliders.factors[:k]) != names or sliders.factor_sd is None:
        raise ValueError(f"analysis.pca.decouple needs sliders fitted to {names} (a regression or decoded "
                         f"method), got method {sliders.method!r} with factors {sliders.factors}")  # fmt: skip
    sd, values = np.asarray(sliders.factor_sd[:k], dtype=np.float64), np.asarray(cfg.values)
    readout = projection(sliders)  # a window keeps reading as the fitted sliders read it
    helpers = helper_steps(latents, latent_steps(sliders), cfg.helpers)
    best, best_leak = sliders, float("inf")
    for r in range(cfg.rounds + 1):
        settings = random_settings(cfg.bases, sliders.n_sliders, cfg.base_range, seed + SEED_OFFSET * (r + 1))
        pool = np.concatenate([latent_steps(sliders), helpers if r < cfg.rounds else helpers[:0]])
        bases = sweep_bases(sliders, settings, len(pool))
        sweeps = sweep_directions(model, normalizer, body, bases, pool, values, batch_size)
        effects = effect_matrix(base_effects(sweeps, values, sd, names))
        now = leak(effects)
        label = "fitted" if r == 0 else f"after round {r}/{cfg.rounds}"
        log(f"pca: decouple, {label}: leak {now:.3f}; decoded effect per slider unit (factor SDs; columns "
            f"{', '.join(names)}): {np.array2string(effects[:k], precision=3, suppress_small=True)}")  # fmt: skip
        if now < best_leak:
            best, best_leak = replace(sliders, effect_per_unit=np.diag(effects[:k]) * sd, readout=readout), now
        if r < cfg.rounds:
            sliders = remix(sliders, mixing(effects, cfg.ridge), pool)
    if best.method != sliders.method or not np.array_equal(best.basis, sliders.basis):
        log(f"pca: decouple keeps the sliders with the least leak ({best_leak:.3f})")
    return best
