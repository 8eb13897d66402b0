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

A mix of straight directions cancels only the linear part of an off-target effect. :func:`straighten`
(``analysis.pca.straighten``, after the phase dial) also gives each factor slider a latent offset per
squared unit, so that it is a curve along which the other factors do not bend either.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass, replace

import numpy as np

from walkvae.analysis import claims, gait
from walkvae.analysis.encoding import decode
from walkvae.analysis.pca import (
    Sliders,
    dial_settings,
    latent_steps,
    projection,
    random_settings,
    sliders_to_latent,
    with_steps,
)
from walkvae.sections import field_names, strict_section

SEED_OFFSET = 10_000  # the bases of round r use seed + SEED_OFFSET·(r + 1): never the evaluation's bases
STRAIGHTEN_SEED_OFFSET = 70_000  # straighten: the pool's bases seed + this, round r's seed + this·(r + 2)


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
    def from_config(cls, cfg: Mapping, where: str = "analysis.pca.decouple") -> DecoupleConfig:
        """The section at ``where`` (``analysis.pca.decouple`` or ``analysis.pca.straighten``), checked."""
        cfg = strict_section(cfg, field_names(cls), where)
        out = cls(
            rounds=int(cfg["rounds"]),
            bases=int(cfg["bases"]),
            values=tuple(float(v) for v in cfg["values"]),
            base_range=float(cfg["base_range"]),
            ridge=float(cfg["ridge"]),
            helpers=int(cfg["helpers"]),
        )
        if out.rounds < 0 or out.bases < 2 or out.helpers < 0:
            raise ValueError(f"{where}: rounds and helpers must be >= 0 and bases >= 2, "
                             f"got {out.rounds}, {out.helpers}, {out.bases}")  # fmt: skip
        if len(out.values) < 3 or list(out.values) != sorted(set(out.values)):
            raise ValueError(f"{where}.values must be >= 3 ascending distinct values, got {out.values}")
        if not (np.isfinite(out.ridge) and out.ridge >= 0):
            raise ValueError(f"{where}.ridge must be finite and >= 0, got {out.ridge}")
        return out


@dataclass(frozen=True)
class StraightenConfig(DecoupleConfig):
    """``analysis.pca.straighten`` (see ``conf/analysis/default.yaml``): :class:`DecoupleConfig`'s keys and
    the step of each round's correction (``gain``), the claims' monotone tolerance and how much of the
    input's own monotone share a straightened slider may lose (``monotone_slack``)."""

    gain: float
    monotone_tol_sd: float
    monotone_slack: float

    @classmethod
    def from_config(cls, cfg: Mapping, where: str = "analysis.pca.straighten") -> StraightenConfig:
        cfg = strict_section(cfg, field_names(cls), where)
        shared = DecoupleConfig.from_config({key: cfg[key] for key in field_names(DecoupleConfig)}, where)
        out = cls(**vars(shared), gain=float(cfg["gain"]), monotone_tol_sd=float(cfg["monotone_tol_sd"]),
                  monotone_slack=float(cfg["monotone_slack"]))  # fmt: skip
        if not 0 < out.gain <= 1:
            raise ValueError(f"{where}.gain must be in (0, 1], got {out.gain}")
        for key in ("monotone_tol_sd", "monotone_slack"):
            if not (np.isfinite(getattr(out, key)) and getattr(out, key) >= 0):
                raise ValueError(f"{where}.{key} must be finite and >= 0, got {getattr(out, key)}")
        return out


def measure_latents(model, normalizer, body: gait.Body, z: np.ndarray, batch_size: int = 512) -> dict[str, np.ndarray]:
    """The factors ``{name: [B, V]}`` of the clips decoded from latents ``z [B, V, C]``."""
    clips = normalizer.invert(decode(model, z.reshape(-1, z.shape[-1]), batch_size))
    return {k: v.reshape(z.shape[:2]) for k, v in gait.measure(clips, body).items()}


def sweep_directions(model, normalizer, body: gait.Body, bases: np.ndarray, steps: np.ndarray, values: np.ndarray,
                     batch_size: int = 512) -> list[dict[str, np.ndarray]]:  # fmt: skip
    """Per latent step ``steps [P, C]`` and its bases ``bases [P, B, C]``: the factors ``{name: [B, V]}``
    decoded at ``bases[p] + v · steps[p]``."""
    return [measure_latents(model, normalizer, body, base[:, None, :] + values[None, :, None] * step[None, None, :],
                            batch_size) for base, step in zip(bases, steps, strict=True)]  # fmt: skip


def slider_sweeps(model, normalizer, body: gait.Body, sliders: Sliders, settings: np.ndarray, swept: range,
                  values: np.ndarray, batch_size: int = 512) -> list[dict[str, np.ndarray]]:  # fmt: skip
    """Per slider of ``swept``: the factors ``{name: [B, V]}`` decoded where that slider is at each of
    ``values`` and the others at ``settings [B, K]`` (:func:`walkvae.analysis.pca.sliders_to_latent`: along
    a straightened slider's curve, as the claims and the app set it)."""
    out = []
    for k in swept:
        at = np.repeat(np.asarray(settings, dtype=np.float64)[:, None, :], len(values), axis=1)
        at[:, :, k] = values
        out.append(measure_latents(model, normalizer, body, sliders_to_latent(sliders, at), batch_size))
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
    if not gait.claimed_first(sliders.factors) or sliders.factor_sd is None:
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


# ----------------------------------------------------------------------------------------------------------
# Straightening: the bends a linear mix cannot cancel


def curve_fits(sweeps: list[Mapping[str, np.ndarray]], values: np.ndarray, factor_sd: np.ndarray,
               names: tuple[str, ...]) -> tuple[np.ndarray, np.ndarray, np.ndarray]:  # fmt: skip
    """Per swept slider and factor, in factor SDs: the slope ``[K, F]`` and the bend (per unit squared)
    ``[K, F]`` of the base-averaged sweep curve's quadratic (:func:`walkvae.analysis.claims.mean_curve_fit`,
    0 where the factor is seen at fewer than three values), and its range over the sweep ``[K, F]``
    (the claims' off-target change, :func:`walkvae.analysis.claims.curve_range`; NaN there)."""
    slope, bend = (np.zeros((len(sweeps), len(names))) for _ in range(2))
    span = np.full((len(sweeps), len(names)), np.nan)
    for k, sweep in enumerate(sweeps):
        for j, name in enumerate(names):
            fit = claims.mean_curve_fit(sweep[name], values)
            if fit is not None:
                bend[k, j], slope[k, j] = fit[0] / factor_sd[j], fit[1] / factor_sd[j]
                span[k, j] = claims.quadratic_range(fit, values) / factor_sd[j]
    return slope, bend, span


def off_target_share(span: np.ndarray) -> np.ndarray:
    """``[K]``: how far each slider moves the other factors, bends included, over how far it moves its own:
    the squared off-diagonal ranges of its row of ``span [K, K]`` (:func:`curve_fits`) over the squared
    diagonal one (a factor never seen counts as unmoved)."""
    span = np.nan_to_num(np.asarray(span, dtype=np.float64))
    own = np.diag(span) ** 2
    return (np.sum(span**2, axis=1) - own) / np.maximum(own, 1e-12)


def own_monotone(sweeps: list[Mapping[str, np.ndarray]], values: np.ndarray, factor_sd: np.ndarray,
                 names: tuple[str, ...], tol_sd: float) -> np.ndarray:  # fmt: skip
    """``[K]``: the share of bases along which slider ``k`` moves its own factor monotonically (the claims'
    ``gen_monotone``, :func:`walkvae.analysis.claims.factor_effect`; NaN where it is seen too rarely)."""
    return np.array([claims.factor_effect(sweep[names[k]], values, factor_sd[k], False, tol_sd)["monotone"]
                     for k, sweep in enumerate(sweeps)])  # fmt: skip


def cancelling(effects: np.ndarray, target: np.ndarray, ridge: float) -> np.ndarray:
    """``D [K, P]`` whose row ``k`` minimises ‖d E − t_k‖² + λ‖d‖² for the pool's effects ``E [P, F]`` and
    the changes asked of each slider ``target [K, F]``, λ = ridge × the mean squared row norm of ``E``."""
    effects = np.asarray(effects, dtype=np.float64)
    lam = ridge * float(np.mean(np.sum(effects**2, axis=1))) + 1e-12
    gram = effects @ effects.T + lam * np.eye(len(effects))
    return np.linalg.solve(gram, effects @ np.asarray(target, dtype=np.float64).T).T


def straighten(sliders: Sliders, model, normalizer, body: gait.Body, latents: np.ndarray, cfg: StraightenConfig,
               seed: int, batch_size: int = 512, log: Callable[[str], None] = print) -> Sliders:  # fmt: skip
    """The claimed factor sliders given a latent offset per squared unit (``curvature``: each slider is then
    the curve ``z(s) = z₀ + s·step + s²·curvature``) and re-mixed steps, so that decoded from random
    settings of the others (on the phase dial, as the claims draw them) each leaves the other factors
    where they were, bends included, without losing its own monotone effect.

    A mix of directions (:func:`decouple`) cancels an off-target effect that is linear in the slider; a
    bend (an inverted U in the other step, measured by the claims as :func:`walkvae.analysis.claims.curve_range`)
    it cannot, as any straight line through the decoder bends. The pool is the sliders' steps and
    ``cfg.helpers`` helper directions; their effects ``E`` are measured once, along straight lines. Then
    ``cfg.rounds`` times: every factor slider is swept along its curve and each factor's slope and bend
    fitted (:func:`curve_fits`); ``cfg.gain`` × the pool mixes that cancel (:func:`cancelling`) the other
    factors' slopes are added to the slider's step, and those that cancel their bends to its curvature
    (its own factor's bend is left: straightening it costs the slider range and monotone share). Each
    slider keeps, of the input and every round, the step and curvature that move the other factors least
    (:func:`off_target_share`) among those whose own monotone share (:func:`own_monotone`) is within
    ``cfg.monotone_slack`` of the input's: a long curvature takes the latent where the decoder's steps turn
    back, and a slider that bends nothing but turns back is no better."""
    names = gait.CLAIMED_FACTORS
    k = len(names)
    if not gait.claimed_first(sliders.factors) or sliders.factor_sd is None:
        raise ValueError(f"analysis.pca.straighten needs sliders fitted to {names} (a regression or decoded "
                         f"method), got method {sliders.method!r} with factors {sliders.factors}")  # fmt: skip
    sd, values = np.asarray(sliders.factor_sd[:k], dtype=np.float64), np.asarray(cfg.values)
    steps = latent_steps(sliders)
    pool = np.concatenate([steps, helper_steps(latents, steps, cfg.helpers)])
    settings = dial_settings(sliders, cfg.bases, cfg.base_range, seed + STRAIGHTEN_SEED_OFFSET)
    log(f"pca: straighten, measuring {len(pool)} directions (the {sliders.n_sliders} sliders' steps and "
        f"{len(pool) - sliders.n_sliders} helpers) over {cfg.bases} dial settings x {len(values)} values")  # fmt: skip
    lines = sweep_directions(model, normalizer, body, sweep_bases(sliders, settings, len(pool)), pool, values,
                             batch_size)  # fmt: skip
    effects = effect_matrix(base_effects(lines, values, sd, names))
    curvature = np.zeros_like(steps) if sliders.curvature is None else np.array(sliders.curvature, dtype=np.float64)
    current = sliders
    kept = {"steps": steps.copy(), "curvature": curvature.copy(), "off": np.full(k, np.inf),
            "slope": np.full(k, np.nan), "round": np.zeros(k, dtype=int)}  # fmt: skip
    for r in range(cfg.rounds + 1):
        settings = dial_settings(sliders, cfg.bases, cfg.base_range, seed + STRAIGHTEN_SEED_OFFSET * (r + 2))
        sweeps = slider_sweeps(model, normalizer, body, current, settings, range(k), values, batch_size)
        slope, bend, span = curve_fits(sweeps, values, sd, names)
        off, monotone = off_target_share(span), own_monotone(sweeps, values, sd, names, cfg.monotone_tol_sd)
        if r == 0:
            floor = monotone - cfg.monotone_slack  # a round that makes a slider less monotone than this: not kept
        label = "input" if r == 0 else f"after round {r}/{cfg.rounds}"
        log(f"pca: straighten, {label}: off-target share {np.array2string(off, precision=4)}, own monotone share "
            f"{np.array2string(monotone, precision=3)}; range over the sweep in factor SDs (columns "
            f"{', '.join(names)}): {np.array2string(span, precision=3, suppress_small=True)}")  # fmt: skip
        better = (off < kept["off"]) & ((monotone >= floor) | (r == 0))
        for key, now in (("steps", steps[:k]), ("curvature", curvature[:k]), ("off", off), ("slope", np.diag(slope))):
            kept[key][:k][better] = now[better]
        kept["round"][better] = r
        if r < cfg.rounds:
            steps[:k] += cfg.gain * cancelling(effects, -(slope - np.diag(np.diag(slope))), cfg.ridge) @ pool
            curvature[:k] += cfg.gain * cancelling(effects, -(bend - np.diag(np.diag(bend))), cfg.ridge) @ pool
            current = replace(with_steps(current, steps, current.method), curvature=curvature.copy())
    log("pca: straighten keeps " + ", ".join(f"slider {j + 1} ({name}) from {'the input' if n == 0 else f'round {n}'}"
                                             for j, (name, n) in enumerate(zip(names, kept["round"], strict=True))))
    if not kept["round"].any():
        return sliders
    method = sliders.method if sliders.method.endswith("+straightened") else f"{sliders.method}+straightened"
    return replace(with_steps(sliders, kept["steps"], method), curvature=kept["curvature"],
                   effect_per_unit=kept["slope"] * sd)  # fmt: skip
