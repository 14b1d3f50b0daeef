"""pip installs the built package into a virtual environment, without the network."""

import os
import pathlib
import subprocess
import sys

import keepout


def test_pip_installs_the_build_offline(tmp_path):
    build = pathlib.Path(keepout.__file__).resolve().parents[1]  # build/<preset>/python
    venv = tmp_path / "venv"
    subprocess.run([sys.executable, "-m", "venv", "--system-site-packages", str(venv)], check=True)
    env = {k: v for k, v in os.environ.items() if k != "PYTHONPATH"}
    subprocess.run([str(venv / "bin" / "pip"), "install", "-q", "--no-build-isolation", "--no-index", str(build)],
                   check=True, env=env, capture_output=True)
    out = subprocess.run([str(venv / "bin" / "python"), "-c",
                          "import keepout; e = keepout.parallel_env(); e.reset(seed=1); print(keepout.__file__)"],
                         check=True, env=env, cwd=tmp_path, capture_output=True, text=True)
    assert str(venv) in out.stdout
