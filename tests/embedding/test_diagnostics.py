"""The embedding diagnostics tell an informative z from noise and catch a copycat."""

import torch
from tensordict import TensorDict

from srtd_torchrl.embedding.diagnostics import embedding_diagnostics


def windows_data(context: str) -> tuple[TensorDict, torch.Tensor]:
    g = torch.Generator().manual_seed(0)
    n, tasks = 2000, 4
    task = torch.arange(n) // (n // tasks)
    action = torch.rand(n, 2, generator=g) * 2 - 1
    step = torch.arange(n) % 50
    previous = torch.roll(action, 1, dims=0)
    z = {"task": torch.nn.functional.one_hot(task).float() + 0.1 * torch.randn(n, tasks, generator=g),
         "noise": torch.randn(n, tasks, generator=g),
         "copycat": torch.cat([previous, torch.zeros(n, 2)], dim=1)}[context]
    observation = torch.randn(n, 3, generator=g)  # carries no task
    return TensorDict({"observation": observation, "action": action, "task_id": task, "step_count": step}, [n]), z


def diagnose(context: str, **kwargs) -> dict:
    data, z = windows_data(context)
    return embedding_diagnostics(data, z=z, **kwargs)


def test_an_embedding_of_the_task_is_told_from_noise():
    informative, noise = diagnose("task", seed=0), diagnose("noise", seed=0)
    assert informative["task_probe_accuracy"]["z"] > 0.95 and informative["task_probe_accuracy"]["observation_and_z"] > 0.95
    assert abs(noise["task_probe_accuracy"]["z"] - 0.25) < 0.08 and noise["chance"] == 0.25
    assert abs(noise["task_probe_accuracy"]["observation"] - 0.25) < 0.08
    assert abs(noise["copycat_r2"]) < 0.05


def test_an_embedding_that_copies_the_last_action_is_caught():
    report = diagnose("copycat", seed=0)
    assert report["copycat_r2"] > 0.99 and report["task_probe_accuracy"]["z"] < 0.35


def test_the_diagnostics_are_seeded_and_capped():
    assert diagnose("task", seed=3) == diagnose("task", seed=3)
    assert diagnose("task", seed=3, max_rows=500)["rows"] == 500
