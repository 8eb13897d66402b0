"""DVC stage synthesize: the synthetic gait data set (BVH clips on the CMU rig + INDEX.tsv with true factors).

Reads ``synthetic.*`` from params.yaml and writes ``<synthetic.out_dir>/`` (replaced as a whole) and the
stick-figure picture ``synthetic.plot`` of one turning clip.
"""

from __future__ import annotations

import collections
import time
from collections.abc import Mapping
from pathlib import Path

from walkvae.config import section
from walkvae.motion.bvh import read_bvh
from walkvae.synthetic.dataset import SyntheticConfig, generate_dataset
from walkvae.synthetic.plot import stick_figure


def main(params: Mapping) -> int:
    cfg = section(params, "synthetic")
    start = time.perf_counter()
    rows = generate_dataset(SyntheticConfig.from_config(cfg), cfg["out_dir"])
    seconds = time.perf_counter() - start
    frames = sum(int(r["frames"]) for r in rows)
    categories = collections.Counter(r["category"] for r in rows)
    subjects = len({r["subject"] for r in rows})
    if cfg.get("plot"):
        shown = next((r for r in rows if r["category"] == "walk_turn"), rows[0])
        motion = read_bvh(Path(cfg["out_dir"]) / shown["file"], float(cfg["unit_scale"]))
        f = {k: float(v) for k, v in shown.items() if k.startswith("true_")}
        title = f"{shown['file']}: steps {f['true_step_left']:.2f} / {f['true_step_right']:.2f} m, "
        title += f"turning {f['true_turning_deg_s']:+.0f} deg/s, {f['true_cadence']:.2f} steps/s"
        stick_figure(motion, cfg["plot"], frames=8, seconds=2.0, title=title)
    print(
        f"synthesize: {len(rows)} clips ({', '.join(f'{k} {v}' for k, v in sorted(categories.items()))}), "
        f"{subjects} subjects, {frames} frames in {seconds:.1f} s → {cfg['out_dir']}"
    )
    return 0

