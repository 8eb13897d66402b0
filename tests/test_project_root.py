"""The project root a stage reads params.yaml from: where DVC runs it (also a queued experiment's copy)."""

from __future__ import annotations

from pathlib import Path

from walkvae import project

CHECKOUT = Path(project.__file__).resolve().parents[2]


def test_the_root_is_the_project_dvc_runs_the_stage_in(tmp_path, monkeypatch):
    monkeypatch.delenv("WALKVAE_PROJECT_ROOT", raising=False)
    copy = tmp_path / "exps" / "tmpabc"  # like .dvc/tmp/exps/<tmp> of a queued experiment
    (copy / "conf").mkdir(parents=True)
    (copy / "conf" / "config.yaml").write_text("defaults: []\n")
    (copy / "dvc.yaml").write_text("stages: {}\n")
    monkeypatch.chdir(copy)
    assert project.project_root() == copy.resolve()
    monkeypatch.chdir(tmp_path)  # not a project: the checkout this package lives in
    assert project.project_root() == CHECKOUT
    monkeypatch.setenv("WALKVAE_PROJECT_ROOT", str(tmp_path / "elsewhere"))
    monkeypatch.chdir(copy)
    assert project.project_root() == (tmp_path / "elsewhere").resolve()


def test_the_project_root_is_found_by_a_leaf():
    """walkvae.config and the pure packages' readers of conf/ (walkvae.common_skeleton) share the one finder,
    which therefore imports nothing of walkvae; and features/ reach conf/ without walkvae.config."""
    from walkvae import dvcgraph

    graph = dvcgraph.import_graph(CHECKOUT / "src")
    assert not [d for d in graph["walkvae.project"] if d != "walkvae"]
    assert "walkvae.project" in graph["walkvae.config"] and "walkvae.project" in graph["walkvae.common_skeleton"]
    assert not [m for m, deps in graph.items() if m.startswith(("walkvae.features", "walkvae.common_skeleton"))
                and "walkvae.config" in deps]
