"""`pushplan robot-sim`: a simulated "real table" serving the robot protocol."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated, Any

import tyro

from pushplan.execution.loop import ExecutionConfig


def robot_sim(
    plan: Annotated[Path, tyro.conf.Positional],
    port: int = 8765,
    host: str = "127.0.0.1",
    perturb: Annotated[str, tyro.conf.arg(metavar="friction=F,mass=M,com=C,pose=P")] = "",
    seed: int = ExecutionConfig.seed,
    connections: int = 0,
    engine: str = "mujoco",
) -> int:
    """Be a "real table" for `execute --robot-address`: serve the robot protocol over a perturbed simulated world.

    Each connection is a fresh world, drawn as `execute` draws trial T's (T: the
    client's hello, `execute`'s trial), with the same --perturb and --seed.

    Args:
        plan: A plan.json (its problem: the scene and the start), or a problem file (.toml).
        port: The TCP port to listen on (0: any free one; the line printed says which).
        host: The address to listen on.
        perturb: Ranges, as `execute --perturb`.
        seed: Seed of the perturbations, as `execute --seed`.
        connections: Serve this many connections, then stop; 0: until interrupted.
        engine: The world's physics: mujoco (the planner's model) or pybullet (the same scene in PyBullet,
            `pip install 'pushplan[pybullet]'`; an arm's push is its tip's line; docs/pybullet.md).
    """
    from pushplan.config.problem import Problem
    from pushplan.errors import PushplanError
    from pushplan.execution.protocol import serve_command
    from pushplan.execution.tables import table_for
    from pushplan.result.plan import Plan
    from pushplan.robots.registry import robot_for
    from pushplan.sim.perturb import Perturbation, world_name

    problem = Problem.load(plan) if plan.suffix == ".toml" else Plan.load(plan).problem
    perturbation = Perturbation.parse(perturb)
    ExecutionConfig(seed=seed).validated()
    table = table_for(engine)
    kind = robot_for(problem.scene)
    served = iter(range(1 << 62))

    def session(hello: dict) -> tuple[Any, Any, dict]:
        trial = hello.get("trial", next(served))
        if not (isinstance(trial, int) and trial >= 0):
            raise PushplanError(f"a hello's trial must be a non-negative integer, got {trial!r}")
        robot, factors = table(problem, perturbation, seed, trial)
        # Another engine's world is never the model's, whatever its parameters: calibration keeps them apart.
        name = world_name(perturbation, seed, trial)
        name = name if engine == "mujoco" else f"{engine}, {name}"
        print(f"robot-sim: trial {trial}, {name}: {factors.text()}", flush=True)
        return robot, kind, {"robot": problem.scene.robot, "trial": trial, "world": name, "factors": factors.to_dict()}

    serve_command(session, name="robot-sim", host=host, port=port, connections=connections)
    return 0
