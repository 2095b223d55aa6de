from functools import partial

import numpy as np
import torch
from tensordict.nn import TensorDictModule

from srtd_torchrl.conditioning import OneHotConditioning
from srtd_torchrl.envs import get_suite
from srtd_torchrl.evaluation import SuiteEvaluator

TASKS = ["reach-v3", "drawer-close-v3"]


class ScriptedExperts(torch.nn.Module):
    """Meta-World's scripted expert of each row's task, as a batched TorchRL policy."""

    def __init__(self, tasks):
        super().__init__()
        from metaworld.policies import ENV_POLICY_MAP

        self.experts = [ENV_POLICY_MAP[t]() for t in tasks]

    def forward(self, observation, context):
        return torch.stack([torch.as_tensor(e.get_action(o.numpy()), dtype=torch.float32)
                            for e, o in zip(self.experts, observation, strict=True)])


def evaluate(module):
    evaluator = SuiteEvaluator("mt10", tasks=TASKS, episodes_per_task=5, env_kwargs={"max_episode_steps": 200})
    policy = TensorDictModule(module, in_keys=["observation", "task_context"], out_keys=["action"])
    return evaluator.evaluate(policy, OneHotConditioning(num_tasks=10).online())


def test_scripted_experts_score_high_both_ways():
    result = evaluate(ScriptedExperts(TASKS))
    for score in result.tasks:
        assert score.success_last >= 0.8 and score.success_any >= score.success_last
    assert result.mean_success_last >= 0.8


def test_a_random_policy_scores_low():
    gen = torch.Generator().manual_seed(0)
    result = evaluate(lambda obs, ctx: torch.rand(obs.shape[0], 4, generator=gen) * 2 - 1)
    assert result.mean_success_last <= 0.2


def test_every_task_sees_its_own_one_hot_and_configurations():
    seen = []

    def record(obs, ctx):
        seen.append(ctx.argmax(-1).tolist())
        return torch.zeros(obs.shape[0], 4)

    evaluator = SuiteEvaluator(get_suite("mt10"), tasks=TASKS, episodes_per_task=2, env_kwargs={"max_episode_steps": 3})
    evaluator.evaluate(TensorDictModule(record, ["observation", "task_context"], ["action"]),
                       OneHotConditioning(num_tasks=10).online())
    assert seen[0] == [0, 5] and len(seen) == 6
    assert [env.config_index for env in evaluator.envs] == [1, 1]
    assert np.isfinite(evaluator.evaluate(TensorDictModule(record, ["observation", "task_context"], ["action"]),
                                          OneHotConditioning(num_tasks=10).online()).mean_return)


def test_progress_shows_a_bar_once_building_or_evaluating_takes_long(monkeypatch, capsys):
    import srtd_torchrl.evaluation.evaluator as module

    zero = TensorDictModule(lambda obs, ctx: torch.zeros(obs.shape[0], 4), ["observation", "task_context"], ["action"])

    def build_and_evaluate(progress):
        evaluator = SuiteEvaluator("mt10", tasks=TASKS, episodes_per_task=2, env_kwargs={"max_episode_steps": 3},
                                   progress=progress)
        evaluator.evaluate(zero, OneHotConditioning(num_tasks=10).online())
        return capsys.readouterr().err

    assert build_and_evaluate(True) == ""  # quicker than the delay
    # as if each step took longer than the delay and than tqdm's refresh interval
    monkeypatch.setattr(module, "PROGRESS_DELAY_S", 0.0)
    monkeypatch.setattr(module, "tqdm", partial(module.tqdm, mininterval=0.0))
    shown = build_and_evaluate(True)
    assert "mt10 envs" in shown and "2/2" in shown and "eval mt10" in shown and "episode" in shown
    assert build_and_evaluate(False) == ""


def test_the_policy_runs_on_the_evaluator_s_threads_and_the_count_comes_back():
    before = torch.get_num_threads()
    torch.set_num_threads(2)
    try:
        counts = []

        def record(obs, ctx):
            counts.append(torch.get_num_threads())
            return torch.zeros(obs.shape[0], 4)

        policy = TensorDictModule(record, ["observation", "task_context"], ["action"])
        for threads in (1, 2):
            evaluator = SuiteEvaluator("mt10", tasks=TASKS, episodes_per_task=1, env_kwargs={"max_episode_steps": 2},
                                       threads=threads)
            evaluator.evaluate(policy, OneHotConditioning(num_tasks=10).online())
            assert set(counts) == {threads} and torch.get_num_threads() == 2
            counts.clear()
    finally:
        torch.set_num_threads(before)
