"""Wall time of the paper's 30-trial experiment with the local executor and with Ray, same worker count.

    python benchmarks/executors.py [--workers 2] [--trials 10]

Runs `pushplan experiment` twice into temporary folders (the local process pool, then a
local Ray instance with as many CPUs), prints both wall times, their ratio, and whether
the two results files agree trial for trial, timings aside (they do whenever every trial
ends at the goal or at its iteration cap rather than at its time limit).
"""

from __future__ import annotations

import argparse
import json
import tempfile
import time
from pathlib import Path

from pushplan.studies.experiments import Executor, ExperimentConfig, run_experiment


def without_timings(row: dict) -> dict:
    row = json.loads(json.dumps(row))
    row.pop("wall_time_s", None)
    for node in row.get("path", []):
        node.pop("time_s", None)
    return row


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--trials", type=int, default=10, help="trials per N (N = 4, 8, 12)")
    args = parser.parse_args()
    cfg = ExperimentConfig(trials=args.trials)
    rows, walls = {}, {}
    with tempfile.TemporaryDirectory() as tmp:
        for kind in ("local", "ray"):
            clock = time.perf_counter()
            rows[kind] = run_experiment(cfg, Path(tmp) / kind, args.workers, executor=Executor(kind))
            walls[kind] = time.perf_counter() - clock
            solved = sum(r.get("success", False) for r in rows[kind].values())
            print(f"{kind:>5}: {walls[kind]:7.1f} s wall for {len(rows[kind])} trials ({solved} solved)", flush=True)
    same = rows["local"].keys() == rows["ray"].keys() and all(
        without_timings(rows["local"][k]) == without_timings(rows["ray"][k]) for k in rows["local"]
    )
    print(f"ray / local wall time: {walls['ray'] / walls['local']:.3f}; results identical (timings aside): {same}")


if __name__ == "__main__":
    main()
