"""Top-down pictures of the drone maps with a flown trajectory (``python -m srtd_torchrl.envs.drone.render DIR``).

Each of the six tasks is flown for one episode by the goal-seeking controller and drawn from
above: obstacles (darker = taller), the trajectory, the start and the goals it was given.
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

from srtd_torchrl.envs.drone.env import DRONE_TASKS, DroneNavigationEnv
from srtd_torchrl.envs.drone.heuristic import goal_seeking_action
from srtd_torchrl.envs.drone.maps import HALF, HEIGHT


def draw_task(task: str, path: Path, *, steps: int = 200, seed: int = 0) -> Path:
    """Fly ``task`` once and write its top-down picture to ``path`` (PNG)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.patches import Rectangle

    env = DroneNavigationEnv(task, task_id=DRONE_TASKS.index(task), num_tasks=len(DRONE_TASKS), max_episode_steps=steps)
    obs, _ = env.reset(seed=seed)
    trail, goals = [env.sim.position.copy()], [env.goal.copy()]
    for _ in range(steps):
        obs, _, _, _, info = env.step(goal_seeking_action(obs))
        trail.append(env.sim.position.copy())
        if info["success"]:
            goals.append(env.goal.copy())
    trail = np.array(trail)
    fig, ax = plt.subplots(figsize=(5, 5))
    for (cx, cy, cz), (hx, hy, hz) in env.world.boxes:
        shade = 0.85 - 0.6 * min((cz + hz) / HEIGHT, 1.0)
        ax.add_patch(Rectangle((cx - hx, cy - hy), 2 * hx, 2 * hy, color=(shade, shade, shade + 0.05)))
    ax.plot(trail[:, 0], trail[:, 1], color="tab:red", linewidth=1.2, label="flight")
    ax.scatter(*trail[0, :2], color="tab:blue", zorder=3, label="start")
    goal_xy = np.array(goals)[:, :2]
    ax.scatter(goal_xy[:, 0], goal_xy[:, 1], marker="*", s=90, color="tab:green", zorder=3, label="goals")
    ax.set_xlim(-HALF - 0.3, HALF + 0.3)
    ax.set_ylim(-HALF - 0.3, HALF + 0.3)
    ax.set_aspect("equal")
    ax.set_title(f"{task} ({int(info['goals_reached'])} goals in {steps} steps)")
    ax.legend(loc="lower right", fontsize=7)
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=100)
    plt.close(fig)
    return path


def main(argv: list[str] | None = None) -> None:
    folder = Path((argv if argv is not None else sys.argv[1:] or ["drone_maps"])[0])
    for task in DRONE_TASKS:
        print(f"wrote {draw_task(task, folder / f'{task}.png')}")


if __name__ == "__main__":
    main()
