"""No configuration value may be NaN or infinite: conf/ composed with overrides, params.yaml as a stage reads
it, and training's config, each refused with the key named."""

from __future__ import annotations

import subprocess
import sys

import pytest

from walkvae.config import PROJECT_ROOT, ParamsError, compose, load_params, non_finite_keys, params_text


def test_non_finite_keys_names_nested_dict_and_list_entries():
    tree = {"a": {"b": float("nan"), "c": [1.0, float("-inf")], "ok": "nan"}, "d": True, "e": 3, "f": None}
    assert [key for key, _ in non_finite_keys(tree)] == ["a.b", "a.c[1]"]
    assert non_finite_keys({"x": [{"y": 1e308}], "z": "inf"}) == []


@pytest.mark.parametrize(("override", "key"), [
    ("analysis.pca.decouple.ridge=nan", "analysis.pca.decouple.ridge"),
    ("synthetic.factors.step_length_m=[0.5,inf]", r"synthetic\.factors\.step_length_m\[1\]"),
    ("app.keep_alive_s=inf", "app.keep_alive_s"),
    ("train.beta.max=-inf", "train.beta.max"),
])
def test_composing_a_non_finite_override_names_its_key(override, key):
    with pytest.raises(ParamsError, match=rf"^conf/ with {override.split('=')[0]}=.*: {key} = "):
        compose([override])


def test_a_params_file_with_a_non_finite_value_names_the_file_and_key(tmp_path):
    path = tmp_path / "params.yaml"
    path.write_text("features:\n  normalize:\n    eps: .nan\n  fps: [60, .inf]\n")
    with pytest.raises(ParamsError, match=r"params\.yaml: features\.normalize\.eps = nan .*\(and 1 more\)"):
        load_params(path)


def test_a_stage_reading_a_non_finite_param_stops_with_one_line(tmp_path):
    params = compose(["data=cmu"])
    text = params_text(params).replace("  fps: 60.0\n", "  fps: .nan\n", 1)
    assert "fps: .nan\n" in text
    (tmp_path / "params.yaml").write_text(text)
    run = subprocess.run([sys.executable, "pipelines/retarget.py", str(tmp_path / "params.yaml")], cwd=PROJECT_ROOT,
                         capture_output=True, text=True, timeout=300)
    assert run.returncode == 2, run.stderr[-2000:]
    lines = run.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("retarget: ") and "is not a finite number" in lines[0]


def test_regenerating_params_with_a_nan_override_writes_nothing(tmp_path):
    before = (PROJECT_ROOT / "params.yaml").read_bytes()
    run = subprocess.run([sys.executable, "-m", "walkvae.config", "analysis.pca.decouple.ridge=nan"],
                         cwd=PROJECT_ROOT, capture_output=True, text=True, timeout=300)
    assert run.returncode == 2 and "analysis.pca.decouple.ridge = nan" in run.stderr
    assert "Traceback" not in run.stderr
    assert (PROJECT_ROOT / "params.yaml").read_bytes() == before


CONFIG_NAMES = ("Config", "Settings", "Options", "Limits", "Params")  # the names a config section's class ends with


def _config_classes() -> list[type]:
    """Every dataclass in walkvae built from a conf/ section: those with a ``from_config`` or ``from_params``,
    and those whose name says so (``...Config``, ``...Settings``, ``...Options``, ``...Limits``, ``...Params``).
    The app's modules are walked too where its web stack is installed (walkvae.app has no ``__init__``)."""
    import dataclasses
    import importlib
    import inspect
    import pkgutil

    import walkvae

    names = [info.name for info in pkgutil.walk_packages(walkvae.__path__, "walkvae.")]
    names += [f"walkvae.app.{info.name}" for info in pkgutil.iter_modules([f"{walkvae.__path__[0]}/app"])]
    found = set()
    for name in names:
        try:
            module = importlib.import_module(name)
        except ImportError:  # the app's optional web stack
            if name.startswith("walkvae.app."):
                continue
            raise
        for _, cls in inspect.getmembers(module, inspect.isclass):
            if cls.__module__ == name and dataclasses.is_dataclass(cls) and (
                    hasattr(cls, "from_config") or hasattr(cls, "from_params") or cls.__name__.endswith(CONFIG_NAMES)):
                found.add(cls)
    return sorted(found, key=lambda c: f"{c.__module__}.{c.__qualname__}")


def test_no_config_class_has_a_field_default():
    """A field default is a second default beside conf/'s, and the one a misspelt key would fall back to."""
    import dataclasses

    classes = _config_classes()
    assert {c.__name__ for c in classes} >= {"ClaimsConfig", "DecoupleConfig", "EvalConfig", "FeatureConfig",
                                             "RetargetSettings", "CheckSettings", "BVHLimits", "Source",
                                             "SyntheticConfig", "GaitStyle", "SplitRule", "ContactParams",
                                             "TposeSettings", "DCIConfig", "ExportOptions"}
    defaults = [f"{c.__module__}.{c.__qualname__}.{f.name}" for c in classes for f in dataclasses.fields(c)
                if f.default is not dataclasses.MISSING or f.default_factory is not dataclasses.MISSING]
    assert defaults == []
    try:
        import walkvae.app.server  # noqa: F401
    except ImportError:
        return
    assert "AppSettings" in {c.__name__ for c in classes}


def test_strict_section_names_the_dotted_path_of_an_unknown_or_missing_key():
    from walkvae.sections import strict_section

    assert strict_section({"a": 1, "b": 2}, ("a", "b"), "x.y") == {"a": 1, "b": 2}
    assert strict_section({"a": 1}, ("a",), "x.y", optional={"b": 0}) == {"a": 1, "b": 0}
    with pytest.raises(ParamsError, match=r"^x\.y\.c: unknown key \(known: a, b\); missing x\.y\.b$"):
        strict_section({"a": 1, "c": 2}, ("a", "b"), "x.y")
    with pytest.raises(ParamsError, match=r"^x\.y\.a, x\.y\.b: missing"):
        strict_section({}, ("a", "b"), "x.y")
    with pytest.raises(ParamsError, match=r"^x\.y: expected a mapping of a, b, got null$"):
        strict_section(None, ("a", "b"), "x.y")
