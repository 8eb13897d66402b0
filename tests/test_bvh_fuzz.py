"""The BVH reader under fuzzing (bench/fuzz.py's mutator, a few thousand inputs from a fixed seed): every
input loads as a Motion with finite values within the limits or raises a BVHError naming the file, made
by the reader itself and not by its last-resort catch. bench/fuzz.py runs 100,000."""

from __future__ import annotations

import importlib.util
from pathlib import Path

import pytest

BENCH_FUZZ = Path(__file__).resolve().parents[1] / "bench" / "fuzz.py"


@pytest.fixture(scope="module")
def fuzz():
    spec = importlib.util.spec_from_file_location("bench_fuzz", BENCH_FUZZ)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


@pytest.mark.slow
def test_mutated_files_load_or_raise_only_bvh_errors(fuzz):
    counts, examples = fuzz.fuzz(inputs=4000, seed=13)
    assert counts["backstop"] == 0 and counts["crash"] == 0, dict(examples)
    assert counts["loaded"] >= 50 and counts["rejected"] >= 2000  # the mutations reach both outcomes


@pytest.mark.parametrize("token", ["³", "9" * 5000, "1e-310", "1e308", "nan", "\x00", "\r"])
def test_the_tokens_that_once_broke_the_reader_are_bvh_errors_wherever_they_go(fuzz, token):
    """Each troublesome token in place of every word of the readable seeds."""
    good, _ = fuzz.seed_inputs()
    for data in good:
        words = data.split(b" ")
        for k in range(len(words)):
            edited = b" ".join([*words[:k], token.encode(), *words[k + 1 :]])
            outcome, detail = fuzz.check(edited)
            assert outcome in ("loaded", "rejected"), (outcome, detail, edited[:200])


def test_a_backstop_error_is_told_apart(fuzz, monkeypatch):
    """The fuzzer's check sees through the reader's last-resort catch (a bug it would otherwise miss)."""
    from walkvae.motion import bvh

    def broken(*_args):
        raise IndexError("a reader bug")

    monkeypatch.setattr(bvh, "_parse_motion_header", broken)
    outcome, detail = fuzz.check(fuzz.MIXED_ORDERS)
    assert outcome == "backstop" and "IndexError" in detail
    with pytest.raises(bvh.BVHError, match=r"^x\.bvh:0: unreadable \(IndexError: a reader bug\)$"):
        bvh.parse_bvh_bytes(fuzz.MIXED_ORDERS, "x.bvh")
