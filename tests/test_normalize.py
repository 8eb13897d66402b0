"""Per-channel normalisation: fitted on the training split only, exact round trip, one small npz."""

from __future__ import annotations

import numpy as np
import pytest

from walkvae.features.normalize import Normalizer, normalize_windows


def _windows(rng):
    X = rng.normal(size=(40, 61, 66)) * rng.uniform(0.01, 3.0, size=66) + rng.normal(size=66) * 5
    X[..., 0] = 0.0  # a channel that never moves (the root's local x)
    X[..., 2] = 1e-6 * rng.normal(size=(40, 61))  # and a nearly constant one
    split = np.array(["train"] * 30 + ["val"] * 5 + ["test"] * 5)
    X[30:] += 100.0  # val/test windows far off: they must not leak into the statistics
    return {"X": X.astype(np.float32), "split": split, "subject": np.array(["a"] * 40)}


def test_fit_uses_only_the_training_split_and_floors_the_std():
    windows = _windows(np.random.default_rng(0))
    norm, out = normalize_windows(windows, "train", std_floor=1e-3)
    train = windows["X"][:30].reshape(-1, 66).astype(np.float64)
    np.testing.assert_allclose(norm.mean, train.mean(0), rtol=1e-5, atol=1e-6)
    np.testing.assert_allclose(norm.std[3:], train.std(0)[3:], rtol=1e-5)
    assert norm.std[0] == norm.std[2] == np.float32(1e-3)
    assert norm.count == 30 * 61
    z = out["X"][:30].reshape(-1, 66)
    np.testing.assert_allclose(z[:, 3:].mean(0), 0.0, atol=1e-4)
    np.testing.assert_allclose(z[:, 3:].std(0), 1.0, atol=1e-4)
    assert np.all(np.isfinite(out["X"])) and out["X"].dtype == np.float32
    assert out["split"] is windows["split"]
    assert out["X"][30:, :, 5].mean() > 5  # held-out windows stay off, not re-centred


def test_round_trip_is_exact_to_rounding_and_save_load(tmp_path):
    rng = np.random.default_rng(1)
    windows = _windows(rng)
    norm = Normalizer.fit(windows["X"][:30])
    x64 = windows["X"].astype(np.float64)
    np.testing.assert_allclose(norm.invert(norm.apply(x64)), x64, rtol=0, atol=1e-12)
    x32 = windows["X"]
    back = norm.invert(norm.apply(x32))
    assert back.dtype == np.float32
    assert np.abs(back - x32).max() <= 4 * np.finfo(np.float32).eps * np.abs(x32).max()
    path = tmp_path / "stats.npz"
    norm.save(path)
    assert path.stat().st_size < 4096
    loaded = Normalizer.load(path)
    np.testing.assert_array_equal(loaded.mean, norm.mean)
    np.testing.assert_array_equal(loaded.std, norm.std)
    assert (loaded.std_floor, loaded.count) == (norm.std_floor, norm.count)
    with np.load(path, allow_pickle=False) as data:
        assert data["mean"].shape == data["std"].shape == (66,)
    np.testing.assert_array_equal(loaded.apply(x32), norm.apply(x32))


def test_bad_input_is_reported(tmp_path):
    norm = Normalizer.fit(np.ones((5, 66)))
    with pytest.raises(ValueError, match="66"):
        norm.apply(np.zeros((3, 65)))
    with pytest.raises(ValueError, match="NaN"):
        Normalizer.fit(np.full((3, 66), np.nan))
    with pytest.raises(ValueError, match="split 'train'"):
        normalize_windows({"X": np.zeros((2, 61, 66)), "split": np.array(["val", "test"])}, "train", 1e-3)
    with pytest.raises(FileNotFoundError, match="dvc repro normalize"):
        Normalizer.load(tmp_path / "missing.npz")
