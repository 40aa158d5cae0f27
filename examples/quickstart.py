"""cable_mj in a minute: load a task, step it, score a controller, render a video.

Run from anywhere once the package is installed: ``python examples/quickstart.py [OUT_DIR]``
(writes ``quickstart.mp4`` and ``quickstart.png`` into OUT_DIR, default: a temporary directory).
"""

import sys
import tempfile
from pathlib import Path

import numpy as np

from cable_mj.envs import suite
from cable_mj.envs.rollout import run_episodes, summarize
from cable_mj.envs.target_sets import scenario_set
from cable_mj.methods import load_policy
from cable_mj.physics.params import CableParams
from cable_mj.reports.plots import episode_figure
from cable_mj.reports.render import render_video, simulate

out = Path(sys.argv[1] if len(sys.argv) > 1 else tempfile.mkdtemp(prefix="cable_mj_"))

# 1. The dm_control task: five robots, one object, one target.
env = suite.load("cable5", "reach", task_kwargs={"random": 0})
step = env.reset()
print("target", step.observation["target"], "robot 0 sees", step.observation["inputs"][0])
for _ in range(50):  # one second at the hold voltage: the object stays home
    step = env.step(np.full(5, env.task.params.hold_voltage))
print("after 1 s, distance to target", np.linalg.norm(step.observation["object_position"] - step.observation["target"]))

# 2. A shipped controller on the 100 test targets (the analytic twin: a few seconds).
params = CableParams(n_robots=5)
policy = load_policy("gfs", params)
summary = summarize(run_episodes(params, policy, scenario_set(params, "test"), backend="twin"))
print(f"gfs, 5 robots: {summary['successes']}/{summary['n']} succeed, mean arrival {summary['mean_arrival_s']:.2f} s")

# 3. One episode in MuJoCo, as a video and the paper-style figure.
short = params.with_episode(6.0)
traj = simulate(short, policy, [0.2, -0.1])
frames = render_video(short, traj, out / "quickstart.mp4", fps=25, width=480, height=360, method="gfs")
episode_figure([traj], ["gfs"], short).savefig(out / "quickstart.png", dpi=90)
print(f"wrote {out / 'quickstart.mp4'} ({frames} frames) and {out / 'quickstart.png'}")
