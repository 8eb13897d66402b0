"""DVC stage retarget: resampled clips of any rig → the common 21-joint skeleton.

Reads ``<retarget.in_dir>/<source>.npz`` for every source in ``data.sources`` (rig named by
``data.sources.<source>.rig``), writes ``<retarget.out_dir>/<source>.npz`` (common-skeleton Motions,
clip meta + ``retarget`` residuals), ``<retarget.report>`` (every clip: ok with its residuals, the rig
checks' figures and warnings (``retarget.checks``), or failed and why; a summary per source) and the
figure ``<retarget.plot.out>``. Each warning is also a line on stderr.
"""

from __future__ import annotations

import sys
from pathlib import Path

from walkvae.config import load_params, section
from walkvae.data.retarget_stage import retarget_store, summarize, write_figure
from walkvae.errors import run_stage
from walkvae.files import atomic_write_json
from walkvae.motion.retarget import RetargetSettings, RigCache, check_source_rigs, common_skeleton
from walkvae.motion.rig_check import CheckSettings


def _mm(value) -> str:
    return "n/a" if value is None else f"{1000 * value:.1f}"


def main(argv: list[str] | None = None) -> int:
    args = sys.argv[1:] if argv is None else argv
    params = load_params(*args[:1])  # optional: another params file (tests)
    cfg = section(params, "retarget")
    sources = section(params, "data.sources")
    common = common_skeleton(section(params, "skeleton"))
    settings = RetargetSettings.from_config(cfg)
    rigs = RigCache(common, cfg["rigs"], Path(cfg["rig_dir"]))
    checks = CheckSettings.from_config(cfg["checks"])  # ParamsError or ValueError: one line, exit 2 (run_stage also=)
    check_source_rigs(sources, rigs)  # RetargetError: one line, exit 2 (run_stage)
    in_dir, out_dir = Path(cfg["in_dir"]), Path(cfg["out_dir"])
    entries = []
    for source, source_cfg in sources.items():
        entries += retarget_store(
            in_dir / f"{source}.npz", out_dir / f"{source}.npz", source, source_cfg["rig"], rigs, settings, checks
        )
    summary = summarize(entries)
    atomic_write_json(cfg["report"], {"sources": list(sources), "summary": summary, "clips": entries})
    write_figure(cfg["plot"], out_dir, list(sources), common, rigs, settings, float(section(params, "resample.fps")))
    for source, row in summary.items():
        figures = ", ".join(
            f"{key} mean {_mm(row[key + '_mean_m'])} max {_mm(row[key + '_max_m'])} mm"
            for key in ("feet_residual", "hands_residual", "contact_toe_height")
        )
        warned = f"; rig check warnings in {row['warned']} clip(s)" if row["warned"] else ""
        print(f"retarget {source}: {row['ok']}/{row['clips']} clips; {figures}{warned}")
    for e in entries:
        if e["status"] != "ok":
            print(f"retarget: failed {e['error']}", file=sys.stderr)
        for warning in e.get("warnings") or ():
            print(f"retarget: warning {e['source']}/{e['clip']}: {warning}", file=sys.stderr)
    empty = [source for source, row in summary.items() if row["ok"] == 0]
    for source in empty:
        print(f"retarget: source {source!r}: all {summary[source]['clips']} clip(s) failed (see {cfg['report']})",
              file=sys.stderr)
    return 1 if empty else 0


if __name__ == "__main__":
    run_stage(main, also=(ValueError,))
