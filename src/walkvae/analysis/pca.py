"""Sliders of the latent space: the paper's PCA of the latent means (20 → 3), or directions regressed on the
measured gait factors, and the mappings between slider values and latents.

Either way ``z = mean + (s * scale) @ basis`` with unit-length basis rows:

``pca`` (the paper's, :func:`fit_sliders`)
    the principal directions of the encoded windows' means; a slider of ±1 moves the latent by ±1 standard
    deviation of that component. Reading: |slider| = a leg's step length, its sign the phase.
``pca_dephased`` (:func:`fit_dephased_sliders`)
    the same PCA after the stride phase (cos φ, sin φ) is regressed out of the means: phase explains much of
    the windows' variance, so the paper's PCA spends its first components on it. Reading: monotone.
``regression`` (:func:`fit_regression_sliders`)
    the latent change per standard deviation of each claimed factor (left step, right step, turning), from
    a multiple regression of the means on those factors *and* the stride phase (cos φ, sin φ), so each
    direction holds the other factors and the phase fixed. A slider of +1 asks for one SD more of its
    factor (``factor_mean + s · factor_sd`` in the factor's unit, m or deg/s). Sliders 4 and 5 are the
    phase directions (cos φ, sin φ). Reading: monotone.
``decoded`` (:func:`fit_decoded_sliders`)
    chosen by what the *decoder* does: the factors measured on the decoded latent means of the training
    windows are regressed on those latents (a linear forward model ``F ≈ A (z − mean)``), and slider k is
    the smallest latent change (in the metric of the latents' own covariance) that asks the forward model
    for one SD of factor k and no change of the others, the phase included. For the windows' own factors
    the same geometry gives the regression directions; measured on the decoder's output instead, the
    sliders ask for what the decoder does with a latent, not for what the encoder made of a window, which
    is what a slider is asked in generation. Sliders 4 and 5 are the phase directions. Reading: monotone.

A fitted method's sliders are then shaped (``analysis.pca``, :mod:`walkvae.stages.pca`): read by a
:func:`regression_readout`, decoupled (:mod:`walkvae.analysis.decouple`), made :func:`phase_free` and given
a :func:`phase_dial`, so that a random setting (:func:`random_settings`) puts the stride phase on the circle
of the training windows instead of drawing its two sliders from N(0, 1).
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from walkvae.files import write_npz

QUADRATIC_READOUT = ("readout", "readout_quadratic", "readout_offset")  # the arrays of a quadratic readout
MIN_ROWS_PER_COEFFICIENT = 3  # a fitted slider method refuses fewer observed windows per fitted coefficient
PHASE_FACTORS = ("cos_phase", "sin_phase")  # the stride phase's two sliders of a fitted method, in this order
READOUTS = ("quadratic", "regression", "inverse")  # how a latent reads as slider values (:func:`quadratic_readout`)


def phase_columns(factors: tuple[str, ...]) -> tuple[int, int] | None:
    """The columns of the stride phase's two sliders (cos φ, sin φ) among a slider file's ``factors``, or
    None for a method without them."""
    if not set(PHASE_FACTORS) <= set(factors):
        return None
    cos, sin = (factors.index(f) for f in PHASE_FACTORS)
    return cos, sin


@dataclass(frozen=True)
class Sliders:
    """The slider ↔ latent mapping.

    basis ``[K, C]`` (orthonormal rows, principal directions), mean ``[C]``, scale ``[K]`` (std of each
    component's scores), explained_variance ``[K]`` (variance of each component) and
    explained_variance_ratio ``[K]`` (fraction of the total latent variance).
    """

    basis: np.ndarray
    mean: np.ndarray
    scale: np.ndarray
    explained_variance: np.ndarray
    explained_variance_ratio: np.ndarray
    method: str = "pca"
    reading: str = "paper"
    factors: tuple[str, ...] = ()
    factor_mean: np.ndarray | None = None
    factor_sd: np.ndarray | None = None
    effect_per_unit: np.ndarray | None = None  # [k]: own factor change per slider unit, measured by decoding
    unit_offset: np.ndarray | None = None  # [k]: ... and the decoded factor at 0 (walkvae.analysis.calibration)
    readout: np.ndarray | None = None  # [c, k]: how a latent reads as slider values (None: the pseudo-inverse)
    readout_quadratic: np.ndarray | None = None  # [c(c+1)/2, k]: a quadratic readout's terms (quadratic_terms)
    readout_offset: np.ndarray | None = None  # [k]: ... and its constant (both None: a linear readout)
    phase_radius: float | None = None  # the phase sliders as a dial at this radius (None: two free sliders)
    curvature: np.ndarray | None = None  # [k, c]: latent offset per squared slider unit (None: straight sliders)
    phase_coupling: np.ndarray | None = None  # [k, 2, c]: latent offset per slider unit x phase slider unit

    @property
    def n_sliders(self) -> int:
        return int(self.basis.shape[0])

    @property
    def phase_columns(self) -> tuple[int, int] | None:
        """The columns of the stride phase's two sliders (:func:`phase_columns`)."""
        return phase_columns(self.factors)

    @property
    def latent_dim(self) -> int:
        return int(self.basis.shape[1])


def fit_sliders(mu: np.ndarray, n_components: int = 3, seed: int = 0) -> Sliders:
    """Fit the PCA (scikit-learn, full SVD) of latent means ``mu [N, C]`` to ``n_components`` sliders.

    Each component's sign is fixed so that its largest-magnitude loading is positive (PCA signs are
    arbitrary otherwise, and a refit would flip sliders).
    """
    from sklearn.decomposition import PCA

    mu = np.asarray(mu, dtype=np.float64)
    if mu.ndim != 2:
        raise ValueError(f"latent means must be [N, C], got shape {mu.shape}")
    if not 1 <= n_components <= min(mu.shape):
        raise ValueError(f"n_components must be in 1..{min(mu.shape)} for {mu.shape} latents, got {n_components}")
    if not np.all(np.isfinite(mu)):
        raise ValueError("latent means hold non-finite values")
    pca = PCA(n_components=n_components, svd_solver="full", random_state=seed).fit(mu)
    basis = pca.components_.copy()
    signs = np.sign(basis[np.arange(n_components), np.argmax(np.abs(basis), axis=1)])
    basis *= signs[:, None]
    var = pca.explained_variance_.copy()
    return Sliders(
        basis=basis,
        mean=pca.mean_.copy(),
        scale=np.sqrt(np.maximum(var, 1e-12)),
        explained_variance=var,
        explained_variance_ratio=pca.explained_variance_ratio_.copy(),
    )


def fit_dephased_sliders(mu: np.ndarray, nuisance: np.ndarray, n_components: int = 3, seed: int = 0) -> Sliders:
    """PCA of the latent means ``mu [N, C]`` after a linear fit on ``nuisance [N, M]`` (the phase's cos / sin)
    is subtracted; windows with a non-finite nuisance are left out."""
    mu, nuisance = np.asarray(mu, dtype=np.float64), np.asarray(nuisance, dtype=np.float64)
    keep = np.all(np.isfinite(nuisance), axis=1)
    mu, nuisance = mu[keep], nuisance[keep]
    design = np.concatenate([nuisance - nuisance.mean(axis=0), np.ones((len(mu), 1))], axis=1)
    residual = mu - design[:, :-1] @ np.linalg.lstsq(design, mu, rcond=None)[0][:-1]
    fitted = fit_sliders(residual, n_components, seed)
    return replace(fitted, method="pca_dephased", reading="monotone")


def fit_regression_sliders(
    mu: np.ndarray, factors: np.ndarray, nuisance: np.ndarray, names: tuple[str, ...]
) -> Sliders:
    """Regression sliders (see the module docstring) from latent means ``mu [N, C]``, factors ``[N, K]``
    and the phase covariates ``[N, M]`` (cos φ, sin φ) of the same windows (finite rows only).

    ``names`` names the ``K + M`` columns. The ``M`` phase directions become sliders too, after the ``K``
    factor sliders: the mean latent averages over the stride phase and decodes to a clip that hardly steps,
    so a setting needs its phase to be a walk.
    """
    mu, factors, nuisance = (np.asarray(a, dtype=np.float64) for a in (mu, factors, nuisance))
    covariates = np.concatenate([factors, nuisance], axis=1)
    if len(names) != covariates.shape[1]:
        raise ValueError(f"{len(names)} names for {covariates.shape[1]} factor and phase columns")
    keep = np.all(np.isfinite(covariates), axis=1) & np.all(np.isfinite(mu), axis=1)
    needed = MIN_ROWS_PER_COEFFICIENT * (covariates.shape[1] + 1)
    if keep.sum() < needed:
        raise ValueError(f"regression sliders need at least {needed} windows with every factor observed, "
                         f"got {int(keep.sum())}")
    mu, covariates = mu[keep], covariates[keep]
    c_mean, c_sd = covariates.mean(axis=0), np.maximum(covariates.std(axis=0), 1e-12)
    design = np.concatenate([(covariates - c_mean) / c_sd, np.ones((len(mu), 1))], axis=1)
    directions = np.linalg.lstsq(design, mu, rcond=None)[0][:-1]
    scale = np.maximum(np.linalg.norm(directions, axis=1), 1e-12)
    var = scale**2
    return Sliders(
        basis=directions / scale[:, None],
        mean=mu.mean(axis=0),
        scale=scale,
        explained_variance=var,
        explained_variance_ratio=var / mu.var(axis=0).sum(),
        method="regression",
        reading="monotone",
        factors=tuple(names),
        factor_mean=c_mean,
        factor_sd=c_sd,
    )


def fit_decoded_sliders(
    z: np.ndarray,
    decoded: np.ndarray,
    names: tuple[str, ...],
    factor_sd: np.ndarray,
    factor_mean: np.ndarray,
    reference: np.ndarray | None = None,
) -> Sliders:
    """Decoded sliders (see the module docstring) from latents ``z [N, C]`` and the factors ``[N, K]`` measured
    on their decoded clips (a NaN — a foot that does not step — leaves that row out of that factor's fit).
    ``factor_sd`` / ``factor_mean`` ``[K]`` (of the real training windows) give each slider its unit.
    ``reference`` (default ``z``): the latents whose mean is the sliders' origin and whose covariance is the
    metric the directions are smallest in (the training means, when ``z`` also holds decoded slider settings)."""
    z, decoded = np.asarray(z, dtype=np.float64), np.asarray(decoded, dtype=np.float64)
    factor_sd, factor_mean = np.asarray(factor_sd, dtype=np.float64), np.asarray(factor_mean, dtype=np.float64)
    if len(names) != decoded.shape[1] or factor_sd.shape != (decoded.shape[1],):
        raise ValueError(f"{len(names)} names and {factor_sd.shape} SDs for {decoded.shape[1]} factor columns")
    if not np.all(np.isfinite(z)):
        raise ValueError("latents hold non-finite values")
    reference = z if reference is None else np.asarray(reference, dtype=np.float64)
    mean = reference.mean(axis=0)
    centred = z - mean
    forward = np.empty((decoded.shape[1], z.shape[1]))  # A: factor change per unit latent change
    for k in range(decoded.shape[1]):
        keep = np.isfinite(decoded[:, k])
        if keep.sum() < MIN_ROWS_PER_COEFFICIENT * (z.shape[1] + 1):
            raise ValueError(f"decoded sliders: only {int(keep.sum())} decoded clips with {names[k]} observed")
        design = np.concatenate([centred[keep], np.ones((int(keep.sum()), 1))], axis=1)
        forward[k] = np.linalg.lstsq(design, decoded[keep, k], rcond=None)[0][:-1]
    cov = np.cov(reference - mean, rowvar=False)
    # min (d' cov^-1 d) subject to A d = e_k·sd_k: d = cov A' (A cov A')^-1 e_k·sd_k
    directions = (cov @ forward.T @ np.linalg.inv(forward @ cov @ forward.T) * factor_sd).T
    scale = np.maximum(np.linalg.norm(directions, axis=1), 1e-12)
    var = scale**2
    return Sliders(
        basis=directions / scale[:, None],
        mean=mean,
        scale=scale,
        explained_variance=var,
        explained_variance_ratio=var / np.trace(cov),
        method="decoded",
        reading="monotone",
        factors=tuple(names),
        factor_mean=factor_mean,
        factor_sd=factor_sd,
    )


def with_steps(sliders: Sliders, steps: np.ndarray, method: str) -> Sliders:
    """The sliders whose latent steps (one unit each, :func:`latent_steps`) are ``steps [K, C]``."""
    steps = np.asarray(steps, dtype=np.float64)
    scale = np.maximum(np.linalg.norm(steps, axis=1), 1e-12)
    total = float(np.sum(sliders.explained_variance) / np.sum(sliders.explained_variance_ratio))
    return replace(sliders, basis=steps / scale[:, None], scale=scale, explained_variance=scale**2,
                   explained_variance_ratio=scale**2 / total, method=method)  # fmt: skip


def required_phase_columns(sliders: Sliders, who_needs: str) -> tuple[int, int]:
    """:attr:`Sliders.phase_columns`, or a ValueError "<who_needs> the phase sliders …"."""
    columns = sliders.phase_columns
    if columns is None:
        raise ValueError(f"{who_needs} the phase sliders {PHASE_FACTORS}; method {sliders.method!r} has "
                         f"factors {sliders.factors}")  # fmt: skip
    return columns


def phase_free(sliders: Sliders) -> Sliders:
    """The sliders with each non-phase slider's latent step projected out of the plane of the two phase
    sliders' steps (:attr:`Sliders.phase_columns`).

    A fitted step slider holds the phase fixed on average over the training windows, but a step with a
    component in the phase plane turns the phase angle by an amount that depends on where on the phase
    circle the setting is: + at one stride phase, − half a stride later. Decoded, the steps then enter and
    leave the one-second clip along the sweep, and the slider's effect changes with the setting of the
    others. Out of the plane it moves every setting's phase point alike."""
    columns = required_phase_columns(sliders, "phase-free sliders need")
    steps = latent_steps(sliders)
    plane, _ = np.linalg.qr(steps[list(columns)].T)
    others = [k for k in range(sliders.n_sliders) if k not in columns]
    steps[others] -= (steps[others] @ plane) @ plane.T
    out = with_steps(sliders, steps, f"{sliders.method}+phase-free")
    if sliders.curvature is None:
        return out
    curvature = np.array(sliders.curvature, dtype=np.float64)
    curvature[others] -= (curvature[others] @ plane) @ plane.T
    return replace(out, curvature=curvature)


def readout_rows(mu: np.ndarray, covariates: np.ndarray, sliders: Sliders) -> tuple[np.ndarray, np.ndarray]:
    """The centred latent means ``[n, C]`` and standardised factors ``[n, K]`` (the sliders' own units) of
    the windows whose factors and means are all finite, that a readout is fitted on; a ValueError when
    fewer than the sliders' own fit needs."""
    mu, covariates = np.asarray(mu, dtype=np.float64), np.asarray(covariates, dtype=np.float64)
    keep = np.all(np.isfinite(covariates), axis=1) & np.all(np.isfinite(mu), axis=1)
    needed = MIN_ROWS_PER_COEFFICIENT * (covariates.shape[1] + 1)  # as many as the sliders' own fit needs
    if keep.sum() < needed:
        raise ValueError(f"a regression readout needs at least {needed} windows with every factor observed, "
                         f"got {int(keep.sum())}")  # fmt: skip
    return mu[keep] - sliders.mean, (covariates[keep] - sliders.factor_mean) / sliders.factor_sd


def regression_readout(mu: np.ndarray, covariates: np.ndarray, sliders: Sliders) -> np.ndarray:
    """``[C, K]``: the least-squares prediction of the standardised factors (``(f − factor_mean) /
    factor_sd``, the sliders' own units) from the centred latent means ``mu [N, C]`` of windows whose
    factors are ``covariates [N, K]`` (rows with a non-finite value left out).

    The ``inverse`` readout (the least-squares coordinates of a latent in the sliders' steps) answers
    "which slider setting makes this latent"; a regression slider's steps are fitted the other way round,
    means on factors, so that inverse mixes a window's factors where the latent encodes them nonlinearly
    (synthetic seed 0: its left-step coordinate correlates 0.49 with the windows' left steps). This readout
    answers "what are this window's factors", which is what a window's slider values are read as."""
    centred, target = readout_rows(mu, covariates, sliders)
    return np.linalg.lstsq(centred, target, rcond=None)[0]  # fewer windows than latents: min-norm


def quadratic_terms(z: np.ndarray) -> np.ndarray:
    """``[..., C(C+1)/2]``: the products ``z_i z_j`` (``i <= j``, row-major upper triangle) of ``z [..., C]``."""
    i, j = np.triu_indices(z.shape[-1])
    return z[..., i] * z[..., j]


def quadratic_readout(mu: np.ndarray, covariates: np.ndarray, sliders: Sliders, ridge: float) -> dict:
    """The regression readout with the pairwise products of the latent coordinates as terms too:
    ``{"readout" [C, K], "readout_quadratic" [C(C+1)/2, K], "readout_offset" [K]}`` such that a centred
    latent ``z`` reads as ``z @ readout + quadratic_terms(z) @ readout_quadratic + readout_offset``.

    Fitted by ridge regression on the standardised coordinates and their products (λ = ``ridge`` × the
    number of windows, so it does not shrink with more data), then expressed in latent units. A linear
    readout leaks the other leg where the latent encodes the two step lengths jointly: on the synthetic
    held-out subject the right step's readout has partial ρ with the left step of 0.40 and 0.33 (seeds 1, 2),
    the quadratic one 0.16 and 0.04 (README, The quadratic readout)."""
    centred, target = readout_rows(mu, covariates, sliders)
    sd = np.maximum(centred.std(axis=0), 1e-12)
    terms = np.concatenate([centred / sd, quadratic_terms(centred / sd)], axis=1)
    term_mean, target_mean = terms.mean(axis=0), target.mean(axis=0)
    x = terms - term_mean
    lam = float(ridge) * len(x)
    gram = x.T @ x + lam * np.eye(x.shape[1])  # singular only without a ridge and with few windows: min-norm
    weights = np.linalg.lstsq(gram, x.T @ (target - target_mean), rcond=None)[0]
    linear, quadratic = weights[: len(sd)], weights[len(sd):]
    return {"readout": linear / sd[:, None], "readout_quadratic": quadratic / quadratic_terms(sd)[:, None],
            "readout_offset": target_mean - term_mean @ weights}  # fmt: skip


def read_centred(sliders: Sliders, centred: np.ndarray, linear: np.ndarray) -> np.ndarray:
    """Slider values ``[..., K]`` of centred latents (``z − mean``) through the linear map ``linear [C, K]``
    (:func:`projection`, computed once by a caller that reads often) and the quadratic terms where the
    sliders have a quadratic readout."""
    values = centred @ linear
    if sliders.readout_quadratic is None:
        return values
    return values + quadratic_terms(centred) @ sliders.readout_quadratic + sliders.readout_offset


def phase_dial(sliders: Sliders, mu: np.ndarray) -> Sliders:
    """The sliders with :attr:`Sliders.phase_radius` set to the median radius of the latent means ``mu``
    (the training windows) in the phase sliders' coordinates: a random setting then draws the phase as an
    angle on that circle (:func:`random_settings`). At N(0, 1) the two phase sliders fall inside radius 0.5
    in 12 % of the settings, where the decoded clip hardly steps (synthetic seed 0: a left step in 38 % of
    them, against 92 % on the circle); the training windows lie between radius 1.0 and 2.0 (5th–95th
    percentiles, same model)."""
    columns = required_phase_columns(sliders, "a phase dial needs")
    coords = latent_to_sliders(sliders, mu)[:, list(columns)]
    return replace(sliders, phase_radius=float(np.median(np.hypot(coords[:, 0], coords[:, 1]))))


def random_settings(n: int, k: int, limit: float, seed: int, phase: tuple[int, int] | None = None,
                    radius: float | None = None) -> np.ndarray:  # fmt: skip
    """``[n, k]`` random slider settings: N(0, 1) clipped to ±``limit``; with ``phase`` (two columns) and
    ``radius``, those two columns instead ``radius · (cos θ, sin θ)`` for a uniform θ (the same seed gives
    the same values in the other columns either way)."""
    out = np.clip(np.random.default_rng(seed).normal(size=(n, k)), -limit, limit)
    if phase is not None and radius is not None:
        theta = np.random.default_rng([seed, 1]).uniform(0.0, 2.0 * np.pi, n)
        out[:, phase[0]], out[:, phase[1]] = radius * np.cos(theta), radius * np.sin(theta)
    return out


def dial_settings(sliders: Sliders, n: int, limit: float, seed: int, dial: bool = True) -> np.ndarray:
    """:func:`random_settings` for these sliders, the phase on its dial where they have one and ``dial``."""
    radius = sliders.phase_radius if dial else None
    return random_settings(n, sliders.n_sliders, limit, seed, sliders.phase_columns, radius)


def sliders_to_latent(sliders: Sliders, values: np.ndarray) -> np.ndarray:
    """Latent vectors ``[..., C]`` for slider values ``[..., K]``: mean + (values · scale) @ basis, plus
    values² @ curvature for straightened sliders (:func:`walkvae.analysis.decouple.straighten`), plus
    Σ_k values_k · (phase values @ phase_coupling_k) for phase-coupled ones (:func:`fit_phase_coupling`)."""
    values = np.asarray(values, dtype=np.float64)
    if values.shape[-1] != sliders.n_sliders:
        raise ValueError(f"expected {sliders.n_sliders} slider values in the last axis, got shape {values.shape}")
    z = sliders.mean + (values * sliders.scale) @ sliders.basis
    if sliders.curvature is not None:
        z = z + values**2 @ sliders.curvature
    if sliders.phase_coupling is not None:
        phase = values[..., list(phase_columns(sliders.factors))]
        z = z + np.einsum("...k,...j,kjc->...c", values, phase, sliders.phase_coupling)
    return z


def fit_phase_coupling(mu: np.ndarray, covariates: np.ndarray, sliders: Sliders) -> np.ndarray:
    """``[K, 2, C]``: how each factor slider's latent step turns with the stride phase, as the training
    windows show it: the coefficients of the products (factor × cos φ, factor × sin φ) in the least-squares
    fit of the latent means ``mu [N, C]`` on their standardised factors ``covariates [N, K]`` (the sliders'
    :attr:`Sliders.factors`, in their order; finite rows only), the phase and those products. In slider
    units (a regression slider is one factor SD, a phase slider one SD of cos φ or sin φ), so slider ``k``
    at ``s`` with the phase sliders at ``p`` moves the latent by ``s · p @ coupling[k]`` beyond its step;
    the phase sliders' own rows are 0.

    One latent step per leg cannot lengthen that leg's step at every stride phase: in a one-second clip the
    step a foot takes is early at one phase and late at another, and the encoder puts them in different
    directions (README, Phase-coupled sliders)."""
    columns = list(required_phase_columns(sliders, "phase-coupled sliders need"))
    if sliders.factor_mean is None or sliders.factor_sd is None:
        raise ValueError(f"phase-coupled sliders need sliders fitted to the factors, got method {sliders.method!r}")
    mu, covariates = np.asarray(mu, dtype=np.float64), np.asarray(covariates, dtype=np.float64)
    keep = np.all(np.isfinite(covariates), axis=1) & np.all(np.isfinite(mu), axis=1)
    scores = (covariates[keep] - sliders.factor_mean) / np.maximum(sliders.factor_sd, 1e-12)
    factor_cols = [k for k in range(sliders.n_sliders) if k not in columns]
    factors, phase = scores[:, factor_cols], scores[:, columns]
    products = (factors[:, :, None] * phase[:, None, :]).reshape(len(scores), -1)
    needed = MIN_ROWS_PER_COEFFICIENT * (scores.shape[1] + products.shape[1] + 1)
    if len(scores) < needed:
        raise ValueError(f"phase-coupled sliders need at least {needed} windows with every factor observed, "
                         f"got {len(scores)}")  # fmt: skip
    design = np.concatenate([scores, products, np.ones((len(scores), 1))], axis=1)
    coef = np.linalg.lstsq(design, mu[keep], rcond=None)[0]
    coupling = np.zeros((sliders.n_sliders, 2, sliders.latent_dim))
    coupling[factor_cols] = coef[scores.shape[1]:scores.shape[1] + products.shape[1]].reshape(len(factor_cols), 2, -1)
    return coupling


def latent_to_sliders(sliders: Sliders, z: np.ndarray) -> np.ndarray:
    """Slider values ``[..., K]`` of latents ``[..., C]``: their readout (:func:`read_centred`), by default
    the projection onto the basis, in std units."""
    z = np.asarray(z, dtype=np.float64)
    if z.shape[-1] != sliders.latent_dim:
        raise ValueError(f"expected latents of size {sliders.latent_dim} in the last axis, got shape {z.shape}")
    return read_centred(sliders, z - sliders.mean, projection(sliders))


def latent_steps(sliders) -> np.ndarray:
    """``[k, c]``: the latent step of one unit of each slider (``scale · basis``)."""
    return np.asarray(sliders.scale, dtype=np.float64)[:, None] * np.asarray(sliders.basis, dtype=np.float64)


def projection(sliders) -> np.ndarray:
    """``[c, k]``: the sliders' ``readout`` where they have one (decoupled sliders read a latent as the sliders
    they were fitted as), else the least-squares solution of z − mean = s @ :func:`latent_steps` (for
    orthonormal rows, the projection / scale)."""
    if sliders.readout is None:
        return np.linalg.pinv(latent_steps(sliders))
    return np.asarray(sliders.readout, dtype=np.float64)


def save_sliders(sliders: Sliders, path: str | Path, **extra: np.ndarray) -> None:
    """Write ``sliders.npz`` (basis, mean, scale, explained_variance, explained_variance_ratio, extras) atomically."""
    arrays = {
        "basis": sliders.basis.astype(np.float32),
        "mean": sliders.mean.astype(np.float32),
        "scale": sliders.scale.astype(np.float32),
        "explained_variance": sliders.explained_variance.astype(np.float32),
        "explained_variance_ratio": sliders.explained_variance_ratio.astype(np.float32),
    }
    arrays["method"], arrays["reading"] = np.array(sliders.method), np.array(sliders.reading)
    if sliders.factors:
        arrays["factors"] = np.array(sliders.factors)
        arrays["factor_mean"] = np.asarray(sliders.factor_mean, dtype=np.float32)
        arrays["factor_sd"] = np.asarray(sliders.factor_sd, dtype=np.float32)
    for measured in ("effect_per_unit", "unit_offset", "curvature", "phase_coupling"):
        if getattr(sliders, measured) is not None:
            arrays[measured] = np.asarray(getattr(sliders, measured), dtype=np.float32)
    for optional in QUADRATIC_READOUT if sliders.readout_quadratic is not None else ("readout",):
        if getattr(sliders, optional) is not None:
            arrays[optional] = np.asarray(getattr(sliders, optional), dtype=np.float32)
    if sliders.phase_radius is not None:
        arrays["phase_radius"] = np.array(sliders.phase_radius, dtype=np.float32)
    arrays.update({k: np.asarray(v) for k, v in extra.items()})
    write_npz(path, arrays)


def load_sliders(path: str | Path) -> Sliders:
    """Read a ``sliders.npz`` written by :func:`save_sliders` (the one reader of that file: the app's
    :class:`walkvae.synthesis.decode.SliderBasis` is built from it), with a ValueError naming what is
    missing or inconsistent. ``basis``, ``mean`` and ``scale`` are required; without ``explained_variance``
    a slider's variance is its scale squared."""
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"{path}: no slider file (run the pca stage first)")
    try:
        data = np.load(path, allow_pickle=False)
    except (OSError, ValueError) as err:
        raise ValueError(f"{path}: not a slider file ({err})") from None
    with data:
        missing = [k for k in ("basis", "mean", "scale") if k not in data]
        if missing:
            raise ValueError(f"{path}: missing array(s) {missing} (need basis, mean, scale)")
        basis, mean, scale = (data[k].astype(np.float64) for k in ("basis", "mean", "scale"))
        ev = data["explained_variance"].astype(np.float64) if "explained_variance" in data else scale**2
        ratio = data["explained_variance_ratio"].astype(np.float64) if "explained_variance_ratio" in data else ev * 0
        described = {
            "method": str(data["method"]) if "method" in data else "pca",
            "reading": str(data["reading"]) if "reading" in data else "paper",
        }
        if "factors" in data:
            described.update(factors=tuple(str(f) for f in data["factors"]),
                             factor_mean=data["factor_mean"].astype(np.float64) if "factor_mean" in data else None,
                             factor_sd=data["factor_sd"].astype(np.float64))  # fmt: skip
        for optional in ("effect_per_unit", "unit_offset", "curvature", "phase_coupling", *QUADRATIC_READOUT):
            if optional in data:
                described[optional] = data[optional].astype(np.float64)
        per_unit_shape = np.shape(described.get("effect_per_unit"))
        if "unit_offset" in described and per_unit_shape != described["unit_offset"].shape:
            raise ValueError(f"{path}: a calibration needs effect_per_unit and unit_offset of one shape, got "
                             f"{per_unit_shape} and {described['unit_offset'].shape}")  # fmt: skip
        if "phase_radius" in data:
            described["phase_radius"] = float(data["phase_radius"])
            if not (np.isfinite(described["phase_radius"]) and described["phase_radius"] > 0):
                raise ValueError(f"{path}: phase_radius must be finite and > 0, got {described['phase_radius']}")
    if basis.ndim != 2 or mean.shape != (basis.shape[1],) or scale.shape != (basis.shape[0],):
        raise ValueError(f"{path}: inconsistent shapes basis {basis.shape}, mean {mean.shape}, scale {scale.shape} "
                         "(need [k, c], [c], [k])")  # fmt: skip
    check_readout(described, basis.shape, path)
    check_curvature(described.get("curvature"), basis.shape, path)
    check_phase_coupling(described.get("phase_coupling"), basis.shape, described.get("factors", ()), path)
    return Sliders(basis, mean, scale, ev, ratio, **described)


def check_curvature(curvature: np.ndarray | None, basis_shape: tuple[int, int], where) -> None:
    """A ValueError naming ``where`` unless ``curvature`` is ``None`` or a finite ``[k, c]`` for a ``[k, c]``
    basis."""
    if curvature is None:
        return
    if curvature.shape != tuple(basis_shape):
        raise ValueError(f"{where}: curvature has shape {curvature.shape}, need {tuple(basis_shape)} (one latent "
                         "offset per slider)")  # fmt: skip
    if not np.all(np.isfinite(curvature)):
        raise ValueError(f"{where}: curvature must be finite")


def check_phase_coupling(coupling: np.ndarray | None, basis_shape: tuple[int, int], factors: tuple[str, ...],
                         where) -> None:  # fmt: skip
    """A ValueError naming ``where`` unless ``coupling`` is ``None`` or a finite ``[k, 2, c]`` for a ``[k, c]``
    basis whose factors include the two phase sliders."""
    if coupling is None:
        return
    need = (basis_shape[0], 2, basis_shape[1])
    if coupling.shape != need:
        raise ValueError(f"{where}: phase_coupling has shape {coupling.shape}, need {need} (per slider, one latent "
                         "offset per phase slider)")  # fmt: skip
    if phase_columns(tuple(factors)) is None:
        raise ValueError(f"{where}: phase_coupling needs the phase sliders {PHASE_FACTORS} among the factors, "
                         f"got {tuple(factors)}")  # fmt: skip
    if not np.all(np.isfinite(coupling)):
        raise ValueError(f"{where}: phase_coupling must be finite")


def check_readout(arrays: dict, basis_shape: tuple[int, int], path: Path) -> None:
    """A ValueError naming ``path`` where a slider file's readout arrays do not fit its ``[k, c]`` basis, or
    it has one of the two quadratic arrays without the other (or without the linear part)."""
    k, c = basis_shape
    shapes = {"readout": (c, k), "readout_quadratic": (c * (c + 1) // 2, k), "readout_offset": (k,)}
    present = [name for name in QUADRATIC_READOUT if name in arrays]
    if present and present != ["readout"] and present != list(QUADRATIC_READOUT):
        raise ValueError(f"{path}: a quadratic readout needs all of {list(QUADRATIC_READOUT)}, got {present}")
    for name in present:
        if arrays[name].shape != shapes[name]:
            raise ValueError(f"{path}: {name} has shape {arrays[name].shape}, need {shapes[name]} for a basis "
                             f"of {k} sliders over {c} latents")  # fmt: skip


def fit_model_sliders(
    model,
    x: np.ndarray,
    n_components: int = 3,
    max_windows: int | None = None,
    seed: int = 0,
    batch_size: int = 512,
) -> tuple[Sliders, np.ndarray]:
    """Encode (a seeded random subset of ``max_windows`` of) normalised windows ``x [N, T, D]`` and fit the sliders.

    Returns the :class:`Sliders` and the indices ``[M]`` of the windows used.
    """
    from walkvae.analysis.encoding import encode

    idx = subset(len(x), max_windows, seed)
    mu, _ = encode(model, x[idx], batch_size)
    return fit_sliders(mu, n_components, seed), idx


def subset(n: int, max_items: int | None, seed: int) -> np.ndarray:
    """Sorted indices of a seeded random subset of ``max_items`` out of ``n`` (all when ``None`` or ≥ n)."""
    if n == 0:
        raise ValueError("no windows to choose from")
    if max_items is None or max_items >= n:
        return np.arange(n)
    return np.sort(np.random.default_rng(seed).choice(n, size=int(max_items), replace=False))
