import os
import subprocess
import sys
from pathlib import Path

import pushplan


def test_every_public_name_imports():
    for name in pushplan.__all__:
        assert getattr(pushplan, name) is not None, name


def test_the_problem_loads_without_the_simulator():
    """A problem is plain data: reading one loads neither MuJoCo nor the IK (nor the planners, nor the World)."""
    code = (
        "import sys, pushplan.config, pushplan.config.problem, pushplan.errors;"
        "print(sorted({'mujoco', 'mink', 'scipy', 'qpsolvers', 'trimesh', 'pushplan.sim.world',"
        " 'pushplan.planning'} & set(sys.modules)))"
    )
    src = Path(pushplan.__file__).parent.parent
    out = subprocess.run([sys.executable, "-c", code], env={**os.environ, "PYTHONPATH": str(src)}, capture_output=True)
    assert out.returncode == 0, out.stderr.decode()
    assert out.stdout.decode().strip() == "[]"
