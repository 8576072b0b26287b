"""Plans unchanged: a fixed list of plans and executions, written with their timings stripped, to compare two commits.

    python benchmarks/plans_unchanged.py --out /tmp/before        # on the old commit
    python benchmarks/plans_unchanged.py --out /tmp/after --compare /tmp/before

Every case runs the command a user runs (`python -m pushplan ...`) at a count budget (nodes, iterations and
shortening tries; the clock limits set far out), so the plan does not depend on the machine's speed. Each case
writes OUT/NAME/plan.json (and an execution report where it executes); OUT/digests.json holds the SHA-256 of each
file with every timing (a key ending in `_s`, a push's `duration_s` aside) removed. `--compare` prints which
cases differ and exits 1 if any does.
"""

from __future__ import annotations

import hashlib
import json
import subprocess
import sys
from pathlib import Path

import tyro

COUNT_BUDGET = ["--planner.time-limit", "100000", "--planner.improve", "100000", "--planner.improve-tries", "30"]
PLANNERS = ["two-level", "two-level-paper", "single-level", "greedy", "ompl-rrt", "ompl-kpiece", "ompl-est"]
SUITE = Path(__file__).parent

CASES: dict[str, list[str]] = {
    **{f"finger-seed{s}": ["--robot", "finger", "--seed", str(s)] for s in (1, 2, 3)},
    **{f"katana-seed{s}": ["--robot", "katana", "--seed", str(s), "--max-nodes", "60"] for s in (1, 2, 3)},
    **{
        f"planner-{p}": ["--robot", "finger", "--seed", "1", "--planner", p, "--max-nodes", "40"]
        for p in PLANNERS
        if p != "two-level"
    },
    "clutter-09": ["--problem", str(SUITE / "clutter" / "clutter-09-cylinders-5.toml"), "--max-nodes", "80"],
    "clutter-03": ["--problem", str(SUITE / "clutter" / "clutter-03-slalom.toml"), "--max-nodes", "80"],
    "mesh-lbracket": ["--problem", str(SUITE.parent / "examples" / "lbracket.toml"), "--max-nodes", "60"],
}
EXECUTE = {
    "finger-seed1": ["--closed-loop", "--trials", "6", "--perturb", "friction=0.2,mass=0.2,com=0.005,pose=0.005"]
}


def stripped(value):
    """`value` with every timing removed (keys ending in `_s`, but a push's duration, which the plan fixes)."""
    if isinstance(value, dict):
        return {k: stripped(v) for k, v in value.items() if not k.endswith("_s") or k == "duration_s"}
    if isinstance(value, list):
        return [stripped(v) for v in value]
    return value


def digest(path: Path) -> str:
    text = json.dumps(stripped(json.loads(path.read_text())), sort_keys=True)
    return hashlib.sha256(text.encode()).hexdigest()


def run(out: Path) -> dict[str, str]:
    digests = {}
    for name, args in CASES.items():
        folder = out / name
        cmd = [sys.executable, "-m", "pushplan", "plan", *args, *COUNT_BUDGET, "--workers", "2", "--out", str(folder)]
        done = subprocess.run(cmd, capture_output=True, text=True)
        print(f"{name}: exit {done.returncode}: {done.stdout.strip().splitlines()[-1:]}", flush=True)
        digests[f"{name}/plan.json"] = digest(folder / "plan.json")
        if name in EXECUTE:
            report = folder / "execution.json"
            cmd = [sys.executable, "-m", "pushplan", "execute", str(folder / "plan.json"), *EXECUTE[name]]
            done = subprocess.run(
                [*cmd, "--replan-time", "100000", "--out", str(report)], capture_output=True, text=True
            )
            print(f"{name} execute: exit {done.returncode}: {done.stdout.strip().splitlines()[-1:]}", flush=True)
            digests[f"{name}/execution.json"] = digest(report)
    return digests


def main(out: Path, compare: Path | None = None) -> None:
    """Write the cases under OUT; with COMPARE, the folder of an earlier run, say which differ."""
    digests = run(out)
    (out / "digests.json").write_text(json.dumps(digests, indent=1) + "\n")
    if compare is None:
        return
    before = json.loads((compare / "digests.json").read_text())
    differ = [k for k in sorted(before.keys() | digests.keys()) if before.get(k) != digests.get(k)]
    for key in differ:
        print(f"differs: {key}")
    print(f"{len(digests) - len(differ)} of {len(digests)} files identical (timings aside)")
    sys.exit(1 if differ else 0)


if __name__ == "__main__":
    tyro.cli(main)
