"""Each example of examples/python/, briefly."""

import json
import os
import pathlib
import re
import subprocess
import sys

import pytest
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


def test_ppo_with_gym_vector_env_learns_and_keepout_plays_it(tmp_path):
    """the stock-client PPO example, briefly: 1,500 trials lift the greedy attacker well above random play
    (0.57 against the random defender); its checkpoint is played by keepout play"""
    pytest.importorskip("torch", reason="the example needs PyTorch (Debian: python3-torch)")
    ckpt = tmp_path / "ppo.ckpt"
    out = run("ppo_gym.py", "--trials", "1500", "--eval", "400", "--json", "--save", str(ckpt))
    result = json.loads(out.strip().splitlines()[-1])
    assert result["trials"] >= 1500 and result["greedy"] > 0.75, result
    played = subprocess.run([CLI, "play", "--attacker", f"ckpt:{ckpt}", "--trials", "400", "--seed", "7",
                             "--set", "evaluation.policy=greedy", "--json"], check=True, capture_output=True, text=True)
    d = json.loads(played.stdout)
    assert d["attacker_wins"] / d["trials"] > 0.75, d
