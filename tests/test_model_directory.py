"""The model directory module: the model a config's ``_target_`` names is the one built, for training and
for loading, and every file name comes from one table."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from walkvae.config import compose
from walkvae.features.local_frame import num_channels
from walkvae.models import ConvVAE
from walkvae.models.directory import MODEL_FILES, build_model, load_trained, write_untrained
from walkvae.models.lit_vae import LitVAE


class TaggedVAE(ConvVAE):
    """A ConvVAE a config can name by its own ``_target_``."""


def small_model_config(target: str | None = None) -> dict:
    cfg = {**compose()["model"], "channels": [8, 8, 8], "latent_dim": 4}
    if target is not None:
        cfg["_target_"] = target
    return cfg


def test_the_target_a_config_names_is_built_for_training_and_for_loading(tmp_path):
    cfg = small_model_config(f"{__name__}.TaggedVAE")
    assert type(build_model(cfg)) is TaggedVAE
    assert type(LitVAE(net=cfg).net) is TaggedVAE
    write_untrained(tmp_path / "vae", cfg, np.zeros(num_channels()), np.ones(num_channels()))
    loaded = load_trained(tmp_path / "vae")
    assert type(loaded) is TaggedVAE and loaded.latent_dim == 4


def test_the_default_target_is_the_conv_vae_with_the_same_weights():
    cfg = small_model_config()
    assert cfg["_target_"] == "walkvae.models.conv_vae.ConvVAE"
    torch.manual_seed(3)
    built = build_model(cfg)
    torch.manual_seed(3)
    by_hand = ConvVAE(**{k: v for k, v in cfg.items() if not k.startswith("_")})
    assert type(built) is ConvVAE
    assert all(torch.equal(a, b) for a, b in zip(built.state_dict().values(), by_hand.state_dict().values(),
                                                 strict=True))
    del cfg["_target_"]  # a directory written without the target loads as a ConvVAE
    assert type(build_model(cfg)) is ConvVAE


def test_a_target_that_is_not_a_model_names_the_key():
    with pytest.raises(ValueError, match=r"^model\._target_: torch\.nn\.Identity is not an nn\.Module with encode"):
        build_model({"_target_": "torch.nn.Identity"})


def test_one_table_names_every_file_the_directory_holds(tmp_path):
    write_untrained(tmp_path / "vae", small_model_config(), np.zeros(num_channels()), np.ones(num_channels()))
    written = {p.name for p in (tmp_path / "vae").iterdir()}
    assert written == {MODEL_FILES[k] for k in ("weights", "stats", "config", "sliders")}
