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


def test_a_wheel_installs_into_a_fresh_venv_and_its_version_is_the_commands(tmp_path):
    """pip wheel makes a wheel of the build; it installs into a new venv (no
    network, no build tree afterwards) and keepout.__version__ is what keepout
    --version prints"""
    build = pathlib.Path(keepout.__file__).resolve().parents[1]  # build/<preset>/python
    env = {k: v for k, v in os.environ.items() if k != "PYTHONPATH"}
    maker = tmp_path / "maker"
    subprocess.run([sys.executable, "-m", "venv", "--system-site-packages", str(maker)], check=True)
    dist = tmp_path / "dist"
    made = subprocess.run([str(maker / "bin" / "pip"), "wheel", "-q", "--no-build-isolation", "--no-index", "--no-deps",
                           "-w", str(dist), str(build)], env=env, capture_output=True, text=True)
    assert made.returncode == 0, made.stderr
    wheels = list(dist.glob("keepout-*.whl"))
    assert len(wheels) == 1, wheels
    # a binary wheel for this interpreter and platform, not "py3-none-any"
    tag = f"cp{sys.version_info.major}{sys.version_info.minor}"
    assert wheels[0].name.startswith(f"keepout-{keepout.__version__}-{tag}-{tag}-linux_"), wheels[0].name
    user = tmp_path / "user"
    subprocess.run([sys.executable, "-m", "venv", "--system-site-packages", str(user)], check=True)
    subprocess.run([str(user / "bin" / "pip"), "install", "-q", "--no-index", str(wheels[0])], check=True, env=env,
                   capture_output=True)
    out = subprocess.run([str(user / "bin" / "python"), "-c",
                          "import keepout; e = keepout.parallel_env(); e.reset(seed=1); "
                          "print(keepout.__version__, keepout.__file__)"],
                         check=True, env=env, cwd=tmp_path, capture_output=True, text=True)
    version, where = out.stdout.split()
    assert where.startswith(str(user)), where
    assert version == keepout.__version__
    cli = os.environ.get("KEEPOUT_CLI", str(build.parent / "keepout"))
    said = subprocess.run([cli, "--version"], check=True, capture_output=True, text=True).stdout
    assert said.startswith(f"keepout {version} "), said


def test_another_interpreter_is_told_which_one_the_module_was_built_for():
    """an interpreter that lacks numpy (pyenv's, conda's) gets the reason, not
    only "No module named numpy\""""
    build = pathlib.Path(keepout.__file__).resolve().parents[1]
    code = ("import sys; sys.modules['numpy'] = None\n"  # as an interpreter without numpy
            "try:\n    import keepout\nexcept ImportError as e:\n    print(e)\n")
    out = subprocess.run([sys.executable, "-c", code], env=dict(os.environ, PYTHONPATH=str(build)),
                         capture_output=True, text=True, check=True).stdout
    assert f"was built for Python {keepout._built_for_version} ({keepout._built_for})" in out, out
    assert "docs/INSTALL.md" in out, out


def test_study_runs_deep_jobs_with_the_interpreter_the_module_was_built_for(tmp_path):
    """scripts/study.py's deep jobs use the interpreter in keepout/_version.py,
    whatever interpreter runs the script, and say so when there is no module"""
    import importlib.util

    root = pathlib.Path(__file__).resolve().parents[2]
    spec = importlib.util.spec_from_file_location("study", root / "scripts" / "study.py")
    study = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(study)
    build = pathlib.Path(keepout.__file__).resolve().parents[2]  # build/<preset>
    assert study.Runner(str(build / "keepout"), str(tmp_path), 1).module_python() == keepout._built_for
    lonely = tmp_path / "bin"
    lonely.mkdir()
    try:
        study.Runner(str(lonely / "keepout"), str(tmp_path), 1).module_python()
    except SystemExit as e:
        assert "the deep jobs need the Python module built beside" in str(e)
    else:
        raise AssertionError("a binary without a module beside it was accepted")
