"""dvc.yaml's code deps are the import closure of each stage's script (walkvae.dvcgraph)."""

from __future__ import annotations

import ast
import textwrap
from pathlib import Path

import yaml

from walkvae import dvcgraph

ROOT = Path(__file__).resolve().parents[1]


def test_every_stage_depends_on_the_code_its_script_runs():
    spec = yaml.safe_load((ROOT / "dvc.yaml").read_text())
    assert set(dvcgraph.stage_scripts(spec)) == set(spec["stages"])  # every stage runs a pipelines/ script
    diff = dvcgraph.differences(ROOT, spec)
    assert diff == {}, f"dvc.yaml is stale (python -m walkvae.dvcgraph --write): {diff}"


def test_the_closure_follows_imports_through_modules_and_packages():
    spec = yaml.safe_load((ROOT / "dvc.yaml").read_text())
    deps = dvcgraph.generated_deps(ROOT, spec)
    # the modules the hand-written lists missed
    assert {"src/walkvae/models/conv_vae.py", "src/walkvae/motion/quat.py", "src/walkvae/analysis/pca.py",
            "src/walkvae/analysis/ground_truth.py"} <= set(deps["evaluate"])
    assert {"src/walkvae/models/__init__.py", "src/walkvae/models/plots.py"} <= set(deps["train"])
    assert "src/walkvae/motion/quat.py" in deps["features"]
    # data files read by a literal path
    assert "src/walkvae/synthetic/cmu_motionbuilder_rig.yaml" in deps["synthesize"]
    assert "conf/rig" in deps["retarget"]
    assert not any("conf/config.yaml" in d for d in deps.values())  # composed into params.yaml: params
    assert "src/walkvae/app/server.py" not in deps["evaluate"]
    # an empty package __init__ runs nothing (DVC would warn about an empty dep)
    assert (ROOT / "src/walkvae/__init__.py").stat().st_size == 0
    assert "src/walkvae/__init__.py" not in deps["train"]


def project(tmp_path: Path, listed: list[str]) -> Path:
    """A toy project: pipelines/s.py imports walkvae.a, whose function imports walkvae.pkg.b, which reads
    a yaml beside it."""
    files = {
        "src/walkvae/__init__.py": "VERSION = 1\n",
        "src/walkvae/a.py": "def f():\n    from walkvae.pkg import b\n    return b\n",
        "src/walkvae/pkg/__init__.py": "NAME = 'pkg'\n",
        "src/walkvae/pkg/b.py": "from pathlib import Path\nRIG = Path(__file__).parent / 'rig.yaml'\n",
        "src/walkvae/pkg/rig.yaml": "a: 1\n",
        "src/walkvae/unused.py": "",
        "pipelines/s.py": "import walkvae.a\n",
    }
    for name, text in files.items():
        (tmp_path / name).parent.mkdir(parents=True, exist_ok=True)
        (tmp_path / name).write_text(text)
    deps = "".join(f"      - {d}\n" for d in listed)
    (tmp_path / "dvc.yaml").write_text(textwrap.dedent("""\
        stages:
          s:
            cmd: python pipelines/s.py
            deps:
        """) + deps + "      - data/in  # a data dep\n    outs:\n      - data/out\n")
    return tmp_path


def test_a_module_imported_transitively_but_not_listed_fails_the_check(tmp_path):
    root = project(tmp_path, ["pipelines/s.py", "src/walkvae/a.py", "src/walkvae/unused.py"])
    diff = dvcgraph.differences(root, yaml.safe_load((root / "dvc.yaml").read_text()))
    assert diff["s"]["missing"] == ["src/walkvae/__init__.py", "src/walkvae/pkg/__init__.py",
                                    "src/walkvae/pkg/b.py", "src/walkvae/pkg/rig.yaml"]
    assert diff["s"]["extra"] == ["src/walkvae/unused.py"]
    assert dvcgraph.main(["--check", "--root", str(root)]) == 1


def test_write_regenerates_the_code_deps_and_keeps_the_rest(tmp_path):
    root = project(tmp_path, ["pipelines/s.py", "src/walkvae/unused.py"])
    assert dvcgraph.main(["--write", "--root", str(root)]) == 0
    text = (root / "dvc.yaml").read_text()
    assert "- data/in  # a data dep" in text and "- data/out" in text
    spec = yaml.safe_load(text)
    assert spec["stages"]["s"]["deps"] == ["pipelines/s.py", "src/walkvae/__init__.py", "src/walkvae/a.py",
                                           "src/walkvae/pkg/__init__.py", "src/walkvae/pkg/b.py",
                                           "src/walkvae/pkg/rig.yaml", "data/in"]
    assert dvcgraph.main(["--check", "--root", str(root)]) == 0


def test_every_data_path_in_dvc_yaml_follows_the_paths_in_params(tmp_path):
    """dvc.yaml's data deps, outs, metrics and plots are templated from params.yaml: moved with
    ``paths.*``, each lands under the new folder (a literal would silently disconnect DVC from the stage)."""
    import shutil

    from dvc.repo import Repo

    from walkvae.analysis.report import headline_path
    from walkvae.config import compose, params_text

    params = compose(["paths.data=d2", "paths.models=m2", "paths.reports=r2"])
    shutil.copy(ROOT / "dvc.yaml", tmp_path / "dvc.yaml")
    (tmp_path / "params.yaml").write_text(params_text(params))
    Repo.init(str(tmp_path), no_scm=True)
    stages = {stage.name: stage for stage in Repo(str(tmp_path)).index.stages}
    assert set(stages) == set(yaml.safe_load((ROOT / "dvc.yaml").read_text())["stages"])
    for name, stage in stages.items():
        data = [p.def_path for p in [*stage.deps, *stage.outs]
                if not p.def_path.startswith(dvcgraph.CODE_PREFIXES) and p.def_path != "params.yaml"]
        assert data, name
        assert all(path.startswith(("d2/", "m2/", "r2/")) for path in data), (name, data)
    headline = [o.def_path for o in stages["evaluate"].outs if o.def_path.endswith("headline.json")]
    assert headline == [str(headline_path(params["analysis"]["evaluate"]["metrics"]))]


def test_import_cycles_are_found_round_any_loop():
    graph = {"a": {"b"}, "b": {"c"}, "c": {"a", "d"}, "d": set(), "e": {"e2"}, "e2": {"e"}, "f": {"a"}}
    assert dvcgraph.import_cycles(graph) == [["a", "b", "c"], ["e", "e2"]]
    assert dvcgraph.import_cycles({"a": {"b"}, "b": set()}) == []


def test_the_package_has_no_import_cycle_and_motion_imports_no_stage_code():
    """``motion/`` is the pure core (quaternions, FK/IK, BVH, retargeting): it imports nothing of the
    stages, the clip store, the features or the analysis (only the strict reading of a
    conf/ section, ``walkvae.sections``); no two modules import each other."""
    graph = dvcgraph.import_graph(ROOT / "src")
    assert dvcgraph.import_cycles(graph) == []
    allowed = ("walkvae.motion", "walkvae.errors", "walkvae.files", "walkvae.sections")
    outside = {m: sorted(d for d in deps if not d.startswith(allowed))
               for m, deps in graph.items() if m.startswith("walkvae.motion")}
    assert {m: d for m, d in outside.items() if d} == {}
    assert not [d for d in graph["walkvae.files"] if d != "walkvae"]  # the leaf every writer uses


#: The entry points that may run a stage's code: the sweeps' pca + evaluate of every job, and
#: ``walkvae rig check`` (the retarget stage's checks on a few files). Library code imports no stage.
STAGE_IMPORTERS = {"walkvae.runs", "walkvae.cli"}
#: What a pipelines/ stage script may import: its stage, the params and the stage runner.
SCRIPT_IMPORTS = ("__future__", "sys", "walkvae.config", "walkvae.errors", "walkvae.stages")
SCRIPT_MAX_LINES = 25


def test_every_stage_has_one_module_and_library_code_imports_none():
    """``walkvae.stages.<stage>`` for every DVC stage, each with its ``main``; outside the package only
    the entry points import it."""
    spec = yaml.safe_load((ROOT / "dvc.yaml").read_text())
    modules = {p.stem for p in (ROOT / "src/walkvae/stages").glob("*.py") if p.stem != "__init__"}
    assert modules == set(spec["stages"])
    for name in modules:
        tree = ast.parse((ROOT / "src/walkvae/stages" / f"{name}.py").read_text())
        assert "main" in {n.name for n in tree.body if isinstance(n, ast.FunctionDef)}, name
    graph = dvcgraph.import_graph(ROOT / "src")
    importers = {m for m, deps in graph.items() if not m.startswith("walkvae.stages")
                 and any(d == "walkvae.stages" or d.startswith("walkvae.stages.") for d in deps)}  # fmt: skip
    assert importers <= STAGE_IMPORTERS, sorted(importers - STAGE_IMPORTERS)


def test_every_stage_script_only_runs_its_stage():
    """``pipelines/<stage>.py`` holds no stage logic: a few lines that load the params and run
    ``walkvae.stages.<stage>.main`` through :func:`walkvae.errors.run_stage`."""
    spec = yaml.safe_load((ROOT / "dvc.yaml").read_text())
    for stage, script in dvcgraph.stage_scripts(spec).items():
        text = (ROOT / script).read_text()
        assert len(text.splitlines()) <= SCRIPT_MAX_LINES, script
        tree = ast.parse(text)
        imported = [a.name for n in ast.walk(tree) if isinstance(n, ast.Import) for a in n.names]
        imported += [n.module for n in ast.walk(tree) if isinstance(n, ast.ImportFrom)]
        outside = [m for m in imported if not any(m == a or m.startswith(a + ".") for a in SCRIPT_IMPORTS)]
        assert outside == [], (script, outside)
        stages = {f"{n.module}.{a.name}" if n.module == "walkvae.stages" else n.module
                  for n in ast.walk(tree) if isinstance(n, ast.ImportFrom) and n.module.startswith("walkvae.stages")
                  for a in n.names}  # fmt: skip
        assert stages == {f"walkvae.stages.{stage}"}, (script, stages)
        assert "run_stage" in text, script
