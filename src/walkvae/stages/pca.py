"""DVC stage pca: encode the training windows, fit the sliders (``analysis.pca.method``) → ``analysis.pca.out``
(models/vae/sliders.npz).

:func:`fit_sliders_stage` works on one model directory: the DVC stage (:func:`main`) and
:mod:`walkvae.runs` (every job of a sweep or a seeds experiment) run the same code; the evaluate stage is
:mod:`walkvae.stages.evaluate`."""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import replace
from pathlib import Path

import numpy as np

from walkvae import tracking
from walkvae.analysis import calibration, decouple, encoding, gait, pca
from walkvae.analysis.encoding import encode
from walkvae.analysis.report import body_from_params, load_model
from walkvae.analysis.windows import load_windows, split_rows
from walkvae.config import section
from walkvae.models import directory
from walkvae.sections import strict_section

METHODS = ("pca", "pca_dephased", "regression", "decoded")
FACTOR_METHODS = ("regression", "decoded")  # fitted to SLIDER_FACTORS: the ones analysis.pca.decouple can re-mix
SLIDER_FACTORS = (*gait.CLAIMED_FACTORS, *pca.PHASE_FACTORS)  # what measured sliders are fitted to


def decoded_factors(model, normalizer, z: np.ndarray, body, batch_size: int) -> np.ndarray:
    """``[N, 5]`` :data:`SLIDER_FACTORS` measured on the clips the model decodes from latents ``z [N, C]``."""
    clips = normalizer.invert(encoding.decode(model, z, batch_size))
    return gait.factor_matrix(gait.measure(clips, body), SLIDER_FACTORS)


def fit_measured(method: str, model, normalizer, covariates: np.ndarray, mu: np.ndarray, body, n_components: int,
                 seed: int, batch_size: int, refit: Mapping | None = None) -> pca.Sliders:  # fmt: skip
    """The sliders of a method fitted to the gait factors of the training windows: ``covariates`` (their
    :data:`SLIDER_FACTORS`, measured), ``mu`` their latent means.

    ``decoded``: after the fit on the decoded training means, ``refit["rounds"]`` times ``refit["samples"]``
    random slider settings (N(0, 1) clipped to ±``refit["range"]``: the settings a person and the claims
    use) are decoded and measured too, and the forward model is fitted again on both, so that it holds
    where the sliders are used and not only where the training windows encode."""
    k = len(gait.CLAIMED_FACTORS)
    factors, phase = covariates[:, :k], covariates[:, k:]
    if method == "pca_dephased":
        return pca.fit_dephased_sliders(mu, phase, n_components, seed)
    if method != "decoded":
        return pca.fit_regression_sliders(mu, factors, phase, SLIDER_FACTORS)
    sd, mean = np.nanstd(covariates, axis=0), np.nanmean(covariates, axis=0)
    z, decoded = mu, decoded_factors(model, normalizer, mu, body, batch_size)
    sliders = pca.fit_decoded_sliders(z, decoded, SLIDER_FACTORS, sd, mean)
    if refit is None:
        return sliders
    refit = strict_section(refit, ("rounds", "samples", "range"), "analysis.pca.decoded_refit")
    rng, limit = np.random.default_rng(seed), float(refit["range"])
    for _ in range(int(refit["rounds"])):
        settings = np.clip(rng.standard_normal((int(refit["samples"]), sliders.n_sliders)), -limit, limit)
        at = pca.sliders_to_latent(sliders, settings)
        z = np.concatenate([z, at])
        decoded = np.concatenate([decoded, decoded_factors(model, normalizer, at, body, batch_size)])
        sliders = pca.fit_decoded_sliders(z, decoded, SLIDER_FACTORS, sd, mean, reference=mu)
    return sliders


def read_as_factors(sliders: pca.Sliders, mu: np.ndarray, covariates: np.ndarray, readout: str,
                    ridge: float) -> pca.Sliders:  # fmt: skip
    """The fitted sliders with the ``analysis.pca.readout`` they are read by (``ridge``: the quadratic one's,
    ``analysis.pca.readout_ridge``), fixed now: decoupling and :func:`walkvae.analysis.pca.phase_free` change
    the steps, not how a window reads."""
    if readout == "quadratic":
        return replace(sliders, **pca.quadratic_readout(mu, covariates, sliders, ridge))
    if readout == "regression":
        return replace(sliders, readout=pca.regression_readout(mu, covariates, sliders))
    return replace(sliders, readout=pca.projection(sliders))


def check_method_settings(pcfg: Mapping, decoupling: decouple.DecoupleConfig, straightening: decouple.StraightenConfig,
                          calibrating: calibration.CalibrationConfig) -> None:  # fmt: skip
    """Refuse ``analysis.pca`` settings that the method cannot take, naming the key."""
    method = pcfg["method"]
    if method not in METHODS:
        raise ValueError(f"analysis.pca.method must be one of {METHODS}, not {method!r}")
    if pcfg["readout"] not in pca.READOUTS:
        raise ValueError(f"analysis.pca.readout must be one of {pca.READOUTS}, not {pcfg['readout']!r}")
    ridge = pcfg["readout_ridge"]
    if isinstance(ridge, bool) or not isinstance(ridge, int | float) or not ridge >= 0:
        raise ValueError(f"analysis.pca.readout_ridge must be a number >= 0, got {ridge!r}")
    for key in ("phase_free", "phase_dial", "phase_coupling"):
        if not isinstance(pcfg[key], bool):
            raise ValueError(f"analysis.pca.{key} must be true or false, got {pcfg[key]!r}")
    asked = {"decouple.rounds": (decoupling.rounds, decoupling.rounds > 0),
             "straighten.rounds": (straightening.rounds, straightening.rounds > 0),
             "phase_free": (pcfg["phase_free"], pcfg["phase_free"]),
             "phase_dial": (pcfg["phase_dial"], pcfg["phase_dial"]),
             "phase_coupling": (pcfg["phase_coupling"], pcfg["phase_coupling"]),
             "readout": (pcfg["readout"], pcfg["readout"] != "inverse"),
             "calibration.bases": (calibrating.bases, calibrating.bases > 0)}  # fmt: skip
    for key, (value, on) in asked.items():
        if on and method not in FACTOR_METHODS:
            raise ValueError(f"analysis.pca.{key}={value} needs a method fitted to the gait factors "
                             f"{FACTOR_METHODS}, not {method!r} (experiment=paper: pca without it)")  # fmt: skip


def fit_sliders_stage(params: Mapping, model_dir: Path, out: Path, log: Callable[[str], None] = print) -> pca.Sliders:
    """Encode the ``analysis.pca`` split of the windows, fit the sliders (``analysis.pca.method``), write
    ``out``, log them to MLflow."""
    from walkvae.features.normalize import Normalizer

    cfg, pcfg = section(params, "analysis"), section(params, "analysis.pca")
    method = pcfg["method"]
    decoupling = decouple.DecoupleConfig.from_config(pcfg["decouple"])
    straightening = decouple.StraightenConfig.from_config(pcfg["straighten"])
    calibrating = calibration.CalibrationConfig.from_config(pcfg["calibration"])
    check_method_settings(pcfg, decoupling, straightening, calibrating)
    model = load_model(model_dir, Path(cfg["stats"]))
    windows = load_windows(cfg["windows"], keys=("X", "split"))
    rows = split_rows(windows, pcfg["split"], cfg["windows"])
    used = pca.subset(len(rows), pcfg["max_windows"], int(cfg["seed"]))
    x = windows["X"][rows[used]]
    mu = encode(model, x, int(cfg["batch_size"]))[0]
    if method == "pca":
        sliders = pca.fit_sliders(mu, int(pcfg["n_components"]), int(cfg["seed"]))
    else:
        log(f"pca: measuring the gait factors of {len(used)} {pcfg['split']} windows for the {method} sliders")
        normalizer, body = Normalizer.load(cfg["stats"]), body_from_params(params)
        covariates = gait.factor_matrix(gait.measure(normalizer.invert(x), body), SLIDER_FACTORS)
        sliders = fit_measured(method, model, normalizer, covariates, mu, body, int(pcfg["n_components"]),
                               int(cfg["seed"]), int(cfg["batch_size"]), pcfg["decoded_refit"])  # fmt: skip
        if method in FACTOR_METHODS:
            sliders = read_as_factors(sliders, mu, covariates, pcfg["readout"], float(pcfg["readout_ridge"]))
        if decoupling.rounds:
            sliders = decouple.decouple(sliders, model, normalizer, body, mu, decoupling, int(cfg["seed"]),
                                        int(cfg["batch_size"]), log)  # fmt: skip
        if pcfg["phase_free"]:  # after the decoupling: measured that way round (README, The phase dial)
            sliders = pca.phase_free(sliders)
        if pcfg["phase_dial"]:
            sliders = pca.phase_dial(sliders, mu)
        if pcfg["phase_coupling"]:  # before the straightening, which then measures the coupled sliders
            sliders = replace(sliders, phase_coupling=pca.fit_phase_coupling(mu, covariates, sliders),
                              method=f"{sliders.method}+phase-coupled")  # fmt: skip
        if straightening.rounds:  # on the dial, as the claims draw their bases (README, Straightened sliders)
            sliders = decouple.straighten(sliders, model, normalizer, body, mu, straightening, int(cfg["seed"]),
                                          int(cfg["batch_size"]), log)  # fmt: skip
        if calibrating.bases:  # last: the line of the sliders as the app and the claims set them
            sliders = calibration.calibrate(sliders, model, normalizer, body, calibrating, int(cfg["seed"]),
                                            int(cfg["batch_size"]), log)  # fmt: skip
    pca.save_sliders(sliders, out, windows_used=np.asarray(rows[used], dtype=np.int64))
    ratio = ", ".join(f"{r:.3f}" for r in sliders.explained_variance_ratio)
    dial = "" if sliders.phase_radius is None else f"; phase dial radius {sliders.phase_radius:.2f}"
    log(f"pca: {sliders.method} sliders from {len(used)} {pcfg['split']} windows, {sliders.latent_dim} → "
        f"{sliders.n_sliders}; explained variance ratio {ratio}{dial} → {out}")  # fmt: skip
    run_id = directory.find_run_id(model_dir)
    if run_id:
        metrics = {
            f"pca/explained_variance_ratio/{i + 1}": float(r) for i, r in enumerate(sliders.explained_variance_ratio)
        }
        metrics.update({f"pca/scale/{i + 1}": float(s) for i, s in enumerate(sliders.scale)})
        tags = {f"analysis.pca.{k}": v for k, v in pcfg.items()}
        uri = directory.find_tracking_uri(model_dir) or cfg["tracking_uri"]
        tracking.log_to_run(run_id, uri, metrics, tags, [out], artifact_path=cfg["artifact_path"])
        log(f"pca: logged to MLflow run {run_id}")
    return sliders


def main(params: Mapping) -> int:
    fit_sliders_stage(params, Path(section(params, "analysis.model_dir")), Path(section(params, "analysis.pca.out")))
    return 0
