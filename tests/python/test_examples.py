"""Each example of examples/python/, briefly."""

import os
import pathlib
import re
import subprocess
import sys

from PIL import Image

EXAMPLES = pathlib.Path(__file__).resolve().parents[2] / "examples" / "python"
CLI = os.environ.get("KEEPOUT_CLI", "keepout")


def run(name, *args):
    out = subprocess.run([sys.executable, str(EXAMPLES / name), *args], check=True, capture_output=True, text=True)
    return out.stdout


def test_random_gif(tmp_path):
    gif = tmp_path / "r.gif"
    out = run("random_gif.py", "--trials", "1", "--out", str(gif))
    frames = int(re.match(r"(\d+) frames", out).group(1))
    with Image.open(gif) as im:
        assert im.n_frames == frames > 1


def test_grawolf_gridworld_beats_random_play():
    out = run("grawolf_gridworld.py", "--episodes", "300", "--block", "100")
    random_share = float(re.search(r"random play reaches the goal in ([\d.]+)", out).group(1))
    last = float(re.findall(r"GraWoLF reaches the goal in ([\d.]+)", out)[-1])
    assert last >= 0.8 and last > random_share + 0.5, out


def test_grawolf_v_python_defender_writes_a_checkpoint_the_cli_plays(tmp_path):
    ckpt = tmp_path / "a.ckpt"
    out = run("grawolf_vs_python_defender.py", "--trials", "200", "--block", "100", "--save", str(ckpt))
    assert len(re.findall(r"attacker wins", out)) == 2
    subprocess.run([CLI, "play", "--attacker", f"ckpt:{ckpt}", "--trials", "3"], check=True, capture_output=True)
