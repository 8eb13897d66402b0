"""The stability of the fitted sliders' regression steps over two halves of the training clips."""

import numpy as np

from walkvae.analysis.evaluate import regression_halves_angles
from walkvae.analysis.gait import CLAIMED_FACTORS
from walkvae.analysis.pca import PHASE_FACTORS

FACTORS = (*CLAIMED_FACTORS, *PHASE_FACTORS)


def clips_and_factors(n_clips: int = 40, per_clip: int = 12, seed: int = 0):
    """Windows of ``n_clips`` clips: one value of each claimed factor per clip, a phase per window."""
    rng = np.random.default_rng(seed)
    groups = np.repeat(np.arange(n_clips), per_clip)
    claimed = rng.standard_normal((n_clips, len(CLAIMED_FACTORS)))[groups]
    phase = rng.uniform(0, 2 * np.pi, len(groups))
    return groups, np.column_stack([claimed, np.cos(phase), np.sin(phase)])


def test_a_latent_that_encodes_the_factors_gives_the_same_steps_on_both_halves():
    groups, covariates = clips_and_factors()
    rng = np.random.default_rng(1)
    encoding = rng.standard_normal((len(FACTORS), 20))
    mu = covariates @ encoding + 0.05 * rng.standard_normal((len(groups), 20))
    out = regression_halves_angles(mu, covariates, groups, FACTORS, seed=0)
    assert set(out["angles_deg"]) == set(CLAIMED_FACTORS)
    assert out["max_angle_deg"] < 3.0
    assert max(out["subspace_angles_deg"]) < 3.0


def test_a_latent_unrelated_to_the_factors_gives_steps_far_apart():
    groups, covariates = clips_and_factors()
    mu = np.random.default_rng(2).standard_normal((len(groups), 20))
    out = regression_halves_angles(mu, covariates, groups, FACTORS, seed=0)
    assert min(out["angles_deg"].values()) > 45.0


def test_a_slider_whose_sign_flips_between_halves_reads_as_180_degrees():
    groups, covariates = clips_and_factors()
    first_half = np.isin(groups, np.arange(20))
    mu = np.zeros((len(groups), 20))
    mu[:, :5] = covariates
    mu[:, 0] = np.where(first_half, 1.0, -1.0) * covariates[:, 0]  # the left step's direction flips
    mu += 0.01 * np.random.default_rng(3).standard_normal(mu.shape)
    out = regression_halves_angles(mu, covariates, np.where(first_half, 0, 1), FACTORS, seed=0)
    assert out["angles_deg"]["step_left"] > 170.0
    assert out["angles_deg"]["step_right"] < 5.0
