"""keepout.deep: PPO and DQN (PyTorch) on keepout's environments, saved as
keepout checkpoints that every keepout command plays (docs/PYTHON.md,
"Deep RL").

    from keepout import deep
    summary = deep.train({"ppo": deep.PPO}, attacker="ppo", defender="random",
                         trials=20000, seed=1, save="runs/ppo")
    # keepout play --attacker ckpt:runs/ppo/attacker.ckpt --defender random

or from the command line: python3 -m keepout.deep train --help

ppo_agent and dqn_agent (agent(algorithm, **settings)) are the same
learners one robot at a time, for keepout's experiments:
keepout experiment configs/table1.toml --agent dqn=keepout.deep:dqn_agent
"""

from ._common import evaluate, mlp, save_checkpoint, train  # noqa: F401
from .agent import DeepAgent, agent, dqn_agent, ppo_agent  # noqa: F401
from .dqn import DQN  # noqa: F401
from .ppo import PPO  # noqa: F401

ALGORITHMS = {"ppo": PPO, "dqn": DQN}

__all__ = ["ALGORITHMS", "DQN", "DeepAgent", "PPO", "agent", "dqn_agent", "evaluate", "mlp", "ppo_agent",
           "save_checkpoint", "train"]
