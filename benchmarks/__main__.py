"""`python -m benchmarks [NAME ...] [--quick] [-o results.json]`: the benchmarks, one table.

NAME picks suites (`skin` or `bench_skin`); none runs every suite.

Benchmarks are measurements, not tests: nothing here asserts a time. CI runs
`--quick` once to prove the suite works.
"""

from __future__ import annotations

import importlib
import json
import os
import platform
import sys
from pathlib import Path

SUITES = ["bench_core", "bench_skin", "bench_expr", "bench_ik", "bench_ik_rig", "bench_shapes",
          "bench_flesh", "bench_production", "bench_dyncurves",
          "bench_startup", "bench_view", "bench_farm"]


def machine() -> dict:
    import numpy as np

    return {"python": platform.python_version(), "numpy": np.__version__,
            "cpu": platform.processor() or platform.machine(), "cores": os.cpu_count()}


def main(argv: list[str]) -> int:
    quick = "--quick" in argv
    out = Path(argv[argv.index("-o") + 1]) if "-o" in argv else Path("out/benchmarks.json")
    results = {"machine": machine(), "quick": quick, "suites": {}}
    for name in _chosen(argv):
        if not (Path(__file__).parent / f"{name}.py").exists():
            continue
        module = importlib.import_module(f"benchmarks.{name}")
        print(f"== {name}", flush=True)
        results["suites"][name] = module.run(quick=quick)
    _table(results)
    from rigc.io.atomic import atomic_write_text

    atomic_write_text(out, json.dumps(results, indent=1, default=float) + "\n")
    print(f"wrote {out}")
    return 0


def _chosen(argv: list[str]) -> list[str]:
    """The suites named on the command line (flags and -o's value skipped), else all."""
    skip = {argv.index("-o") + 1} if "-o" in argv else set()
    names = [a if a.startswith("bench_") else f"bench_{a}"
             for i, a in enumerate(argv) if not a.startswith("-") and i not in skip]
    unknown = [n for n in names if n not in SUITES]
    if unknown:
        raise SystemExit(f"unknown benchmark {', '.join(unknown)}; choose from "
                         f"{', '.join(s.removeprefix('bench_') for s in SUITES)}")
    return names or SUITES


def _table(results: dict) -> None:
    core = results["suites"].get("bench_core", {})
    if core:
        print(f"{'case':44} {'frames/s':>10} {'ms/frame':>9} {'Mverts/s':>9} {'peak MB':>8} "
              f"{'vs naive':>8}")
        for c in core["cases"]:
            print(f"{c['case']:44} {c['frames_per_s']:10.1f} {c['ms_per_frame']:9.3f} "
                  f"{c['mverts_per_s']:9.1f} {c['peak_mb']:8.1f} {c['speedup']:7.1f}x")
        for c in core["other"]:
            print("  " + ", ".join(f"{k}: {v:.3f}" if isinstance(v, float) else f"{k}: {v}"
                                   for k, v in c.items()))
    for name, res in results["suites"].items():
        if name != "bench_core":
            print(f"{name}: {json.dumps(res, default=float)}")


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
