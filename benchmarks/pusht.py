"""Push-T judged by gym-pusht: success, coverage, env steps and planning time per episode; the model's error.

    python benchmarks/pusht.py --episodes 50 --first-seed 0 --out runs/pusht
    python benchmarks/pusht.py --episodes 50 --first-seed 0 --out runs/pusht-protocol --protocol
    python benchmarks/pusht.py --calibrate --out runs/pusht-calibration

Episode k is `env.reset(seed=first_seed + k)`: planned on the planar model, executed closed loop on gym-pusht
(in process, or through the robot protocol against a `pusht-sim` server with --protocol), at most 300 env steps.
It writes DIR/episodes.jsonl (env_seed, success, coverage, max_coverage, env_steps, pushes, replans, plan_s) and
prints the summary beside Diffusion Policy's published figures.

--calibrate records the strokes of 3 episodes (env seeds 1000-1002), fits the planar model to them from a
uniform solid's guess (pushplan's default finger friction 0.3, the area's centroid and radius of gyration),
and prints the per-push prediction error before and after, on those strokes and on 3 held-out episodes'.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import threading
from pathlib import Path

from pushplan.planar.calibrate import StrokeRecord, fit, summary
from pushplan.planar.episodes import run_episode, run_episodes, summary_table
from pushplan.planar.model import PlanarModel, PlanarParams
from pushplan.planar.pusht import AGENT_RADIUS_M, t_footprint, uniform_t_footprint
from pushplan.planar.remote import pusht_session
from pushplan.protocol import serve

PUBLISHED = (
    "Diffusion Policy (LeRobot's diffusion_pusht model card, 500 episodes): success 63.8%, mean max coverage 0.959;"
    " the original code 64.2% / 0.957"
)


def served(episodes: int) -> str:
    """Start a pusht-sim server in a thread for `episodes` connections; its address."""
    ready = threading.Event()
    ports: list[int] = []

    def heard(port: int) -> None:
        ports.append(port)
        ready.set()

    session = pusht_session(0)
    threading.Thread(
        target=serve, args=(session,), kwargs={"port": 0, "connections": episodes, "ready": heard}, daemon=True
    ).start()
    ready.wait(30)
    return f"127.0.0.1:{ports[0]}"


def calibration(out: Path) -> None:
    fitted_on: list[dict] = []
    held_out: list[dict] = []
    for seed in (1000, 1001, 1002):
        run_episode(seed, record=fitted_on)
    for seed in (1003, 1004, 1005):
        run_episode(seed, record=held_out)
    train = [StrokeRecord.of(r) for r in fitted_on]
    test = [StrokeRecord.of(r) for r in held_out]
    guess = PlanarParams(mu=0.3)
    uniform = uniform_t_footprint()
    result = fit(uniform, AGENT_RADIUS_M, train, guess)
    rows = [
        ("uniform T, mu 0.3 (before)", result.before),
        ("fitted", result.after),
        ("uniform T, mu 0.3 (before), held out", summary(PlanarModel(uniform, AGENT_RADIUS_M, guess), test)),
        ("fitted, held out", summary(PlanarModel(uniform, AGENT_RADIUS_M, result.params), test)),
        ("gym-pusht's own numbers, held out", summary(PlanarModel(t_footprint(), AGENT_RADIUS_M), test)),
    ]
    lines = [
        f"{len(train)} strokes fitted (env seeds 1000-1002), {len(test)} held out (1003-1005); "
        f"{result.evaluations} model evaluations",
        f"fitted: mu {result.params.mu:.4f}, c {1000 * (result.params.gyration or 0):.2f} mm, "
        f"turning centre {1000 * (uniform.cog[1] + result.params.cog_shift[1]):.2f} mm up the stem "
        f"({1000 * result.params.cog_shift[0]:+.2f} mm across); gym-pusht: mu 0, c 54.77 mm, 45.00 mm",
        "",
        "| planar model | median error | median turn error | mean error | mean turn error |",
        "|---|---|---|---|---|",
    ]
    for name, err in rows:
        lines.append(
            f"| {name} | {1000 * err.median_m:.2f} mm | {err.median_deg:.2f} deg | {1000 * err.mean_m:.2f} mm | "
            f"{err.mean_deg:.2f} deg |"
        )
    text = "\n".join(lines)
    out.mkdir(parents=True, exist_ok=True)
    (out / "calibration.md").write_text(text + "\n")
    (out / "fit.json").write_text(json.dumps(dataclasses.asdict(result.params)) + "\n")
    print(text)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--episodes", type=int, default=50)
    parser.add_argument("--first-seed", type=int, default=0)
    parser.add_argument("--out", type=Path, default=Path("runs/pusht"))
    parser.add_argument("--protocol", action="store_true", help="execute through the protocol against pusht-sim")
    parser.add_argument("--calibrate", action="store_true", help="fit the planar model to recorded strokes instead")
    args = parser.parse_args()
    if args.calibrate:
        calibration(args.out)
        return
    # The server resets its env with seed 0 + the hello's trial, and the client's trial is the env seed.
    address = served(args.episodes) if args.protocol else None
    rows = run_episodes(args.episodes, args.first_seed, args.out, address=address)
    table = summary_table(rows)
    (args.out / "summary.md").write_text(table + "\n\n" + PUBLISHED + "\n")
    print(table)
    print(PUBLISHED)


if __name__ == "__main__":
    main()
