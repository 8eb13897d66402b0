"""DVC stage synthesize: the synthetic gait data set (BVH clips on the CMU rig + INDEX.tsv with true factors).

Reads ``synthetic.*`` from params.yaml and writes ``<synthetic.out_dir>/`` (replaced as a whole).
"""

from __future__ import annotations

import collections
import sys
import time

from walkvae.config import load_params, section
from walkvae.synthetic.dataset import SyntheticConfig, generate_dataset


def main() -> int:
    cfg = section(load_params(), "synthetic")
    start = time.perf_counter()
    rows = generate_dataset(SyntheticConfig.from_config(cfg), cfg["out_dir"])
    seconds = time.perf_counter() - start
    frames = sum(int(r["frames"]) for r in rows)
    categories = collections.Counter(r["category"] for r in rows)
    subjects = len({r["subject"] for r in rows})
    print(
        f"synthesize: {len(rows)} clips ({', '.join(f'{k} {v}' for k, v in sorted(categories.items()))}), "
        f"{subjects} subjects, {frames} frames in {seconds:.1f} s → {cfg['out_dir']}"
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
