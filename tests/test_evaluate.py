"""The pca / evaluate pipeline on constructed walks with a linear stand-in for the VAE (a test double)."""

from __future__ import annotations

import json
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
import torch
import yaml
from PIL import Image

from conf_sections import conf_section
from features_helpers import constructed_walk
from walkvae import tracking
from walkvae.analysis import encoding, pca, report
from walkvae.analysis import evaluate as ev
from walkvae.common_skeleton import common_skeleton
from walkvae.features import local_frame as lf
from walkvae.features import windows as win
from walkvae.features.normalize import Normalizer
from walkvae.models import directory

pytestmark = pytest.mark.slow  # the whole evaluation on constructed walks (~30 s)

FPS = 60.0
SKELETON = yaml.safe_load((Path(__file__).resolve().parents[1] / "conf" / "skeleton" / "common21.yaml").read_text())


class LinearVAE(torch.nn.Module):
    """Test double: a PCA autoencoder with the VAE's encode / decode shapes ([B, 61, 66] ↔ [B, c])."""

    def __init__(self, x: np.ndarray, latent_dim: int = 20):
        super().__init__()
        flat = x.reshape(len(x), -1).astype(np.float64)
        mean = flat.mean(axis=0)
        _, s, vt = np.linalg.svd(flat - mean, full_matrices=False)
        scale = s[:latent_dim] / np.sqrt(len(x) - 1)
        self.latent_dim = latent_dim
        self.shape = x.shape[1:]
        self.register_buffer("mean", torch.tensor(mean, dtype=torch.float32))
        self.register_buffer("basis", torch.tensor(vt[:latent_dim], dtype=torch.float32))
        self.register_buffer("scale", torch.tensor(np.maximum(scale, 1e-6), dtype=torch.float32))

    def encode(self, x):
        mu = ((x.flatten(1) - self.mean) @ self.basis.T) / self.scale
        return mu, torch.full_like(mu, -3.0)

    def decode(self, z):
        return ((z * self.scale) @ self.basis + self.mean).view(-1, *self.shape)


def _clips(rng):
    subjects = {"01": "train", "02": "train", "03": "train", "04": "train", "05": "val", "06": "test"}
    for subject in subjects:
        for c in range(3):
            walk, _ = constructed_walk(
                step_left=rng.uniform(0.4, 0.8),
                step_right=rng.uniform(0.4, 0.8),
                curvature=rng.uniform(-0.6, 0.6),
                step_time=rng.uniform(0.45, 0.6),
                steps=8,
            )
            yield win.ClipInput("cmu", f"{subject}_{c:02d}", subject, walk, FPS)
    yield from ()


@pytest.fixture(scope="module")
def setup(tmp_path_factory):
    root = tmp_path_factory.mktemp("eval")
    rng = np.random.default_rng(0)
    splits = {"sources": {"cmu": {"train": ["01", "02", "03", "04"], "val": ["05"], "test": ["06"]}}}
    features = conf_section("features")
    cfg = win.FeatureConfig.from_config({**features, "window": {"length": 61, "stride": 15},
                                         "splits": {**features["splits"], **splits}})  # fmt: skip
    arrays, _ = win.build_windows(_clips(rng), cfg)
    norm = Normalizer.fit(arrays["X"][arrays["split"] == "train"])
    arrays["X"] = norm.apply(arrays["X"]).astype(np.float32)
    norm.save(root / "stats.npz")
    np.savez(root / "windows.npz", **arrays)
    model_dir = root / "vae"
    model_dir.mkdir()
    norm.save(model_dir / "stats.npz")
    model = LinearVAE(arrays["X"][arrays["split"] == "train"])
    sliders, _ = pca.fit_model_sliders(model, arrays["X"][arrays["split"] == "train"], 3)
    pca.save_sliders(sliders, model_dir / "sliders.npz")
    roles = lf.JointRoles.from_names(common_skeleton().names, cfg.roles)
    body = ev.Body(FPS, report.parents_from_skeleton(SKELETON), roles, cfg.contacts)
    return root, model_dir, model, arrays, body


def _paths(root, model_dir, out="reports", ae_model_dir=None):
    return report.Paths(
        model_dir,
        root / "windows.npz",
        root / "stats.npz",
        model_dir / "sliders.npz",
        root / out / "metrics.json",
        root / out / "plots",
        ae_model_dir,
        root / out / "claims.md",
    )


ANALYSIS = conf_section("analysis")
EVAL = ev.EvalConfig.from_config(ANALYSIS["evaluate"], batch_size=ANALYSIS["batch_size"], seed=ANALYSIS["seed"])
SMALL = dict(
    max_windows=None,
    quality_samples=40,
    max_train_windows=None,
    scoring=replace(EVAL.scoring, permutations=10),
    contact_heights=None,
    dci=replace(EVAL.dci, n_estimators=10),
    claims=replace(EVAL.claims, base_points=12, bootstrap=20, sweep_values=(-2.0, -1.0, 0.0, 1.0, 2.0)),
)


@pytest.fixture(scope="module")
def metrics(setup):
    root, model_dir, model, _, body = setup
    cfg = replace(EVAL, **SMALL)
    with pytest.MonkeyPatch.context() as mp:
        mp.setattr("walkvae.models.directory.load_trained", lambda d: model)
        # The same stand-in as the "autoencoder" baseline: baseline.ae must equal recon.
        plots = {**ANALYSIS["evaluate"]["plots_cfg"], "grid_values": [-2, 0, 2]}
        out = report.run_evaluation(
            _paths(root, model_dir, ae_model_dir=model_dir), body, cfg, plots, log=lambda s: None
        )
    return out


def test_metrics_file_holds_every_key(setup, metrics):
    root = setup[0]
    on_disk = json.loads((root / "reports" / "metrics.json").read_text())
    assert on_disk["recon"]["mpjpe_cm"] == pytest.approx(metrics["recon"]["mpjpe_cm"])
    for key in (
        "recon.mpjpe_cm",
        "recon.mpjpe_local_cm",
        "baseline.pca_full_5.mpjpe_cm",
        "baseline.pca_full_20.mpjpe_local_cm",
        "latent.active_units",
        "latent.total_correlation",
        "latent.mean_abs_offdiag_corr",
        "disentanglement.latents.mig",
        "disentanglement.latents.mig_excess",
        "disentanglement.vae_sliders.sap_null95",
        "disentanglement.pca5.dci.disentanglement",
        "disentanglement.latents.dci.informativeness",
        "factors.observed.step_left",
        "factors.sd.turning",
        "codes.vae_sliders.roles.turning",
        "codes.vae_sliders.encoding.slider_1.partial_step_left",
        "codes.pca5.generation",
        "codes.ae_sliders.encoding",
        "claims.identifiability.r_left_right",
        "claims.C1.tests.gen_change_sd.ci",
        "claims.C3.tests.enc_abs_rho.value",
        "claims.C4.status",
        "claims.C5.status",
        "claims.C6.tests.vae_over_ae_mpjpe_local.pass",
        "claims.R.tests",
        "claims.Q.status",
        "claims.by_code.pca5.C3.status",
        "claims.summary.status.C1",
        "stability.pca_halves_angles_deg",
        "quality.generated.foot_skating_cm_s",
        "quality.real.bone_length_std_cm",
        "quality.generated.jerk_m_s3",
        "val.recon.mpjpe_cm",
        "val.latent.active_units",
    ):
        node = on_disk
        for part in key.split("."):
            assert part in node, f"{key}: no {part!r}"
            node = node[part]
    assert len(on_disk["latent"]["kl_per_dim"]) == 20
    assert on_disk["sliders"]["explained_variance_ratio"][0] >= on_disk["sliders"]["explained_variance_ratio"][1]


def test_numbers_are_what_a_pca_autoencoder_gives(metrics):
    # 20 linear components reconstruct better than the 5-component baseline, locally and globally.
    assert metrics["recon"]["mpjpe_local_cm"] < metrics["baseline"]["pca_full_5"]["mpjpe_local_cm"]
    assert metrics["recon"]["mpjpe_cm"] < metrics["baseline"]["pca_full_5"]["mpjpe_cm"]
    assert metrics["baseline"]["ae"]["mpjpe_cm"] == pytest.approx(metrics["recon"]["mpjpe_cm"])
    assert metrics["latent"]["active_units"] == 20  # unit-variance codes on the train split, ~1 on test
    # The constructed walk's legs stretch a little (the knee is placed, not solved); its swinging foot
    # skims the ground at speed, which a height-only contact counts as skating.
    real, rec = metrics["quality"]["real"], metrics["quality"]["reconstructed"]
    for q in (real, rec, metrics["quality"]["generated"]):
        assert 0.0 < q["contact_fraction"] < 1.0 and q["foot_skating_cm_s"] > 0.0
    assert real["bone_length_std_cm"] < 2.0
    assert "real_low_passed" not in metrics["quality"]  # only a model with an output low-pass has one
    assert rec["bone_length_std_cm"] == pytest.approx(real["bone_length_std_cm"], abs=0.5)
    assert 0.0 <= metrics["disentanglement"]["latents"]["mig"] <= 1.0
    # The stand-in autoencoder is the VAE itself: C6's ratio is exactly 1.
    assert metrics["claims"]["C6"]["tests"]["vae_over_ae_mpjpe_local"]["value"] == pytest.approx(1.0)
    # Every claim has a verdict, and the claims table says the same.
    statuses = metrics["claims"]["summary"]["status"]
    assert set(statuses.values()) <= {"pass", "fail", "not_identifiable", "not_measured"}


def test_failed_metrics_are_listed_not_silently_written(metrics):
    listed = [f["key"].split("[")[0] for f in metrics["failed_metrics"]]
    flat = tracking.flatten_metrics({k: v for k, v in metrics.items() if k != "failed_metrics"})
    nulls = [k for k, v in flat.items() if v is None]
    assert all(any(n == f or n.startswith(f + ".") for f in listed) for n in nulls), (nulls, listed)


def test_an_interval_no_bootstrap_sample_can_give_is_a_reported_failure():
    """A statistic that is NaN in every bootstrap sample (a foot that never steps in a small evaluation) has
    no interval: it is NaN, so that scrub_non_finite lists it with the other failed metrics."""
    from walkvae.analysis import stats

    samples = [np.arange(4)] * 5
    ci = stats.bootstrap_ci(lambda rows: {"seen": float(rows.sum()), "never": float("nan")}, samples)
    assert ci["seen"] == [6.0, 6.0] and np.isnan(ci["never"]).all()
    scrubbed, failures = ev.scrub_non_finite({"C2": {"tests": {"cv": {"value": 0.1, "ci": ci["never"]}}}})
    assert scrubbed["C2"]["tests"]["cv"]["ci"] == [None, None]
    assert [f["key"] for f in failures] == ["C2.tests.cv.ci[0]", "C2.tests.cv.ci[1]"]


def test_a_nan_metric_is_a_reported_failure():
    tree, failures = ev.scrub_non_finite({"a": {"b": float("nan"), "c": 1.0}, "d": [1.0, float("inf")]})
    assert tree == {"a": {"b": None, "c": 1.0}, "d": [1.0, None]}
    assert [f["key"] for f in failures] == ["a.b", "d[1]"]


def test_claims_table_is_written(setup, metrics):
    table = (setup[0] / "reports" / "claims.md").read_text()
    for claim in ("C1", "C2", "C3", "C4", "C5", "C6", "R", "Q"):
        assert f"| {claim} |" in table
    assert table.split("| C3 | ")[1].startswith(metrics["claims"]["C3"]["status"])


def test_figures_are_written_and_not_blank(setup, metrics):
    plots = setup[0] / "reports" / "plots"
    for key, name in report.FIGURES.items():
        if key == "loss":  # the stand-in has no training history
            continue
        image = np.asarray(Image.open(plots / name).convert("L"), dtype=float)
        assert image.std() > 5, f"{name} looks blank"
    gif = Image.open(plots / report.FIGURES["gif"])
    assert gif.n_frames > 10
    # The stand-in has no training history: that figure is a listed failure, not a silent gap.
    assert "figures.loss_curves.png" in {f["key"] for f in metrics["failed_metrics"]}


def test_stats_from_another_data_version_are_refused(setup, tmp_path):
    root, model_dir, *_ = setup
    other = Normalizer.load(root / "stats.npz")
    Normalizer(other.mean + 0.1, other.std).save(tmp_path / "stats.npz")
    with pytest.raises(ValueError, match="another data version"):
        directory.check_stats(model_dir, tmp_path / "stats.npz")
    directory.check_stats(model_dir, root / "stats.npz")


def test_run_id_is_read_from_the_model_dir(tmp_path):
    assert directory.find_run_id(tmp_path) is None
    (tmp_path / "mlflow_run.json").write_text(json.dumps({"run_id": "abc123", "tracking_uri": "sqlite:///x.db"}))
    assert directory.find_run_id(tmp_path) == "abc123"
    assert directory.find_tracking_uri(tmp_path) == "sqlite:///x.db"
    (tmp_path / "mlflow_run.json").write_text('{"run_id": "abc123",\n "tracking_uri": }')
    with pytest.raises(ValueError, match=r"mlflow_run.json:2: not valid JSON"):
        directory.find_run_id(tmp_path)
    (tmp_path / "mlflow_run.json").write_text('["abc123"]')
    with pytest.raises(ValueError, match="expected a JSON object"):
        directory.find_run_id(tmp_path)


def test_parents_from_the_skeleton_config():
    parents = report.parents_from_skeleton(SKELETON)
    index = common_skeleton().index
    assert parents[:5] == [-1, 0, 1, 2, 3] and parents[index("LeftArm")] == index("Spine1")
    with pytest.raises(ValueError, match="skeleton.joints: missing"):
        report.parents_from_skeleton({})


@pytest.mark.parametrize("edit, message", [
    (lambda j: j[3].update(parent="NoSuchJoint"), r"joints\[3\].parent: 'NoSuchJoint' of 'LeftFoot'"),
    (lambda j: j[5].update(offset=[0.1, "x", 0.0]), r"joints\[5\].offset: expected 3 finite numbers"),
    (lambda j: j[6].update(offset=[0.1, float("nan"), 0.0]), r"joints\[6\].offset"),
    (lambda j: j[2].update(name="LeftUpLeg"), r"joints\[2\].name: 'LeftUpLeg' appears twice"),
    (lambda j: j[0].update(parent="Spine"), r"joints\[0\].parent"),
])
def test_the_skeleton_config_reader_names_the_bad_entry(edit, message):
    import copy

    from walkvae.motion.skeleton import joints_from_config

    names, parents, offsets = joints_from_config(SKELETON)
    assert names == common_skeleton().names and offsets.shape == (21, 3) and parents[0] == -1
    bad = copy.deepcopy(dict(SKELETON))
    edit(bad["joints"])
    with pytest.raises(ValueError, match=message):
        joints_from_config(bad)


def test_true_factors_add_a_ground_truth_block(setup):
    _, _, model, arrays, body = setup
    # Each clip's true factors, as the features stage writes them per window: the mean of its windows' proxies
    truths = {n: np.zeros(len(arrays["clip"])) for n in ("true_step_left", "true_step_right", "true_turning_deg_s",
                                                        "true_speed", "true_cadence")}  # fmt: skip
    for clip in np.unique(arrays["clip"]):
        rows = arrays["clip"] == clip
        for true, proxy in zip(truths, ("step_left", "step_right", "turning_deg", "speed", "cadence"), strict=True):
            truths[true][rows] = float(arrays[proxy][rows].mean())
    sl = pca.fit_sliders(encoding.encode(model, arrays["X"])[0], 3)
    cfg = replace(EVAL, **{**SMALL, "splits": ("train",), "quality_samples": 5})
    normalizer = Normalizer.load(setup[0] / "stats.npz")
    result = ev.evaluate(model, normalizer, sl, {**arrays, **truths}, body, cfg, log=lambda s: None)
    block = result.metrics["disentanglement_true"]
    assert block["vae_sliders"]["factors"] == ["true_step_left", "true_step_right", "true_turning_deg_s"]
    assert block["latents"]["factors"][-1] == "true_cadence"
    for code in ("latents", "vae_sliders", "pca5"):
        assert 0.0 <= block[code]["mig"] <= 1.0 and "dci" in block[code] and "mig_excess" in block[code]
    assert block["measured_vs_true"]["step_left"]["pearson"] > 0.5
    without = ev.evaluate(model, normalizer, sl, arrays, body, cfg, log=lambda s: None)
    assert "disentanglement_true" not in without.metrics


def test_headline_holds_the_numbers_a_person_compares(setup, metrics):
    headline = json.loads((setup[0] / "reports" / "headline.json").read_text())
    assert headline == report.headline(metrics)
    assert headline["recon"]["mpjpe_local_cm"] == pytest.approx(metrics["recon"]["mpjpe_local_cm"])
    assert headline["ae"]["mpjpe_local_cm"] == pytest.approx(metrics["baseline"]["ae"]["mpjpe_local_cm"])
    assert headline["latent"]["kl_total"] == pytest.approx(metrics["latent"]["kl_total"])
    assert headline["latent"]["active_units"] == metrics["latent"]["active_units"]
    status = metrics["claims"]["summary"]["status"]
    assert {c: headline["claims"][c] for c in status} == {c: int(s == "pass") for c, s in status.items()}
    assert headline["claims"]["n_pass"] == sum(s == "pass" for s in status.values())
    leaves = [v for group in headline.values() for v in group.values()]
    assert len(leaves) <= 25 and all(v is None or isinstance(v, (int, float)) for v in leaves)


def test_headline_of_a_partial_evaluation_has_nulls_not_errors():
    out = report.headline({"recon": {"mpjpe_local_cm": 2.5}, "latent": {"active_units": True}})
    assert out["recon"] == {"mpjpe_local_cm": 2.5, "mpjpe_cm": None}
    assert out["latent"]["active_units"] is None  # not a number
    assert out["claims"] == {}


def test_the_evaluate_stage_metric_is_the_headline_and_the_full_report_an_out():
    from dvc.repo import Repo

    stages = Repo(str(Path(__file__).resolve().parents[1])).index.stages  # dvc.yaml resolved from params.yaml
    stage = next(s for s in stages if s.name == "evaluate")
    assert [o.def_path for o in stage.outs if o.metric] == ["reports/headline.json"]
    assert "reports/metrics.json" in [o.def_path for o in stage.outs if not (o.metric or o.plot)]


def test_claims_table_shows_the_true_factor_scores_and_the_calibration_check():
    dci = {"disentanglement": 0.7, "informativeness": 0.9}
    scores = {"factors": ["a", "b", "c"], "mig": 0.61, "mig_null95": 0.05, "mig_excess": 0.56, "sap": 0.9,
              "sap_null95": 0.1, "sap_excess": 0.8, "dci": dci}  # fmt: skip
    metrics = {"disentanglement_true": {"vae_sliders": scores, "measured_vs_true": {"step_left": {"pearson": 1.0}}},
               "calibration": {"turning": {"slider": 3, "mae": 2.5, "bias": -0.4, "slope": 0.93, "r2": 0.88,
                                           "n": 2500}}}  # fmt: skip
    text = report.claims_markdown({"code": "vae_sliders"}, metrics)
    assert "## Disentanglement against the true factors" in text and "| vae_sliders | 3 | 0.61 |" in text
    assert "measured_vs_true |" not in text  # not a code
    assert "| turning | 3 | 2.5 | -0.4 | 0.93 | 0.88 | 2500 |" in text
    assert "## Disentanglement against the measured factors" not in text  # no such block given
