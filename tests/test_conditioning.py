"""Every conditioning gives the same context online as in the data, and the ablations are what they claim."""

import numpy as np
import pytest
import torch

from data_collection.episodes import record_episode
from srtd_torchrl.conditioning import (
    CONDITIONINGS,
    STEERED_CONDITIONINGS,
    ConcatConditioning,
    EliteEpisodeConditioning,
    EpisodeMeanConditioning,
    NearestEliteConditioning,
    OneHotConditioning,
    ReturnRankConditioning,
    ReturnRankEliteConditioning,
    TaskCodeConditioning,
    make_conditioning,
    task_means,
)
from srtd_torchrl.data import episodes_to_tensordict
from srtd_torchrl.data.quality import episode_discounted_return
from srtd_torchrl.embedding import EmbeddingConditioning, EmbeddingLearner
from srtd_torchrl.envs import get_suite
from srtd_torchrl.errors import SrtdError
from srtd_torchrl.modules import TASK_CONTEXT


def two_task_data():
    env = get_suite("mt10").make_env("push-v3", max_episode_steps=10)
    rng = np.random.default_rng(0)
    episodes = [record_episode(env, lambda o: rng.uniform(-1, 1, 4), behavior_id=0, seed=s) for s in (0, 1)]
    data = torch.cat([episodes_to_tensordict(episodes[:1], task_id=0), episodes_to_tensordict(episodes[1:], task_id=1)])
    data["global_episode"] = data["task_id"].clone()
    torch.manual_seed(0)
    embedding = EmbeddingConditioning(EmbeddingLearner(observation_dim=39, action_dim=4, n=2, sr_weight=0.0,
                                                       task_hidden=(16,)))
    return episodes, data, embedding


def three_episodes_per_task():
    """Two tasks of three random-action episodes each, episodes numbered across the mix."""
    env = get_suite("mt10").make_env("push-v3", max_episode_steps=6)
    rng = np.random.default_rng(1)
    parts = []
    for task in (0, 1):
        episodes = [record_episode(env, lambda o: rng.uniform(-1, 1, 4), behavior_id=0, seed=10 * task + s)
                    for s in range(3)]
        parts.append(episodes_to_tensordict(episodes, task_id=task))
    data = torch.cat(parts)
    data["global_episode"] = data["task_id"] * 3 + data["episode"]
    torch.manual_seed(0)
    return data, EmbeddingConditioning(EmbeddingLearner(observation_dim=39, action_dim=4, n=2, sr_weight=0.0,
                                                        task_hidden=(16,)))


@pytest.mark.parametrize("name", [name for name in CONDITIONINGS if name not in STEERED_CONDITIONINGS])
def test_online_context_equals_the_datas_at_every_step(name):
    episodes, data, embedding = two_task_data()
    conditioning = make_conditioning(name, num_tasks=2, embedding=embedding, data=data)
    conditioning.annotate(data)
    for task, episode in enumerate(episodes):
        rows = data["task_id"] == task
        online = conditioning.online()
        online.reset(torch.tensor([task]), episode["observation"][:1])
        for t in range(episode.batch_size[0]):
            torch.testing.assert_close(online.current()[0], data[TASK_CONTEXT][rows][t])
            online.observe(episode["action"][t:t + 1], episode["next", "reward"][t:t + 1],
                           episode["next", "observation"][t:t + 1])
            torch.testing.assert_close(online.current()[0], data["next", TASK_CONTEXT][rows][t])


def test_one_hot_embedding_is_the_one_hot_followed_by_z():
    _, data, embedding = two_task_data()
    conditioning = make_conditioning("one_hot_embedding", num_tasks=2, embedding=embedding, data=data)
    assert isinstance(conditioning, ConcatConditioning) and conditioning.dim == 2 + 4
    current, _ = conditioning.contexts(data)
    torch.testing.assert_close(current[:, :2], torch.nn.functional.one_hot(data["task_id"], 2).float())
    torch.testing.assert_close(current[:, 2:], embedding.embed(data)[0])


def test_task_mean_embedding_is_each_tasks_mean_training_z_and_constant():
    _, data, embedding = two_task_data()
    conditioning = make_conditioning("task_mean_embedding", num_tasks=2, embedding=embedding, data=data)
    z = embedding.embed(data)[0]
    assert isinstance(conditioning, TaskCodeConditioning) and conditioning.dim == 4
    for task in (0, 1):
        torch.testing.assert_close(conditioning.codes[task], z[data["task_id"] == task].mean(0))
    current, following = conditioning.contexts(data)
    torch.testing.assert_close(current, following)
    torch.testing.assert_close(task_means(embedding, data, num_tasks=2), conditioning.codes)


def test_episode_mean_embedding_averages_z_over_each_episode_so_far():
    _, data, embedding = two_task_data()
    conditioning = make_conditioning("episode_mean_embedding", num_tasks=2, embedding=embedding, data=data)
    assert isinstance(conditioning, EpisodeMeanConditioning) and conditioning.dim == 4
    z, z_next = embedding.embed(data)
    current, following = conditioning.contexts(data)
    for task in (0, 1):  # one episode each: the second starts its mean afresh
        rows = data["task_id"] == task
        steps = torch.arange(1, int(rows.sum()) + 1).unsqueeze(1)
        torch.testing.assert_close(current[rows], z[rows].cumsum(0) / steps)
        torch.testing.assert_close(following[rows], (z[rows].cumsum(0) + z_next[rows]) / (steps + 1))
    torch.testing.assert_close(following[:-1][data["task_id"][:-1] == data["task_id"][1:]],
                               current[1:][data["task_id"][:-1] == data["task_id"][1:]])


@pytest.mark.parametrize(("fraction", "kept"), [(0.34, 1), (0.67, 2), (1.0, 3)])
def test_task_elite_embedding_trains_on_episode_codes_and_steers_to_the_best_episodes(fraction, kept):
    data, embedding = three_episodes_per_task()
    conditioning = make_conditioning("task_elite_embedding", num_tasks=2, embedding=embedding, data=data,
                                     elite_fraction=fraction)
    assert isinstance(conditioning, EliteEpisodeConditioning) and conditioning.dim == 4
    z = embedding.embed(data)[0]
    current, following = conditioning.contexts(data)
    torch.testing.assert_close(current, following)  # one code per episode, at t and t + 1
    episode = data["global_episode"]
    returns = episode_discounted_return(data["next", "reward"].squeeze(-1), episode, data["step_count"])
    for task in (0, 1):
        codes, ranked = {}, []
        for e in episode[data["task_id"] == task].unique().tolist():
            rows = episode == e
            torch.testing.assert_close(current[rows], z[rows].mean(0).expand(int(rows.sum()), 4))
            codes[e] = z[rows].mean(0)
            ranked.append((float(returns[rows][0]), e))
        best = [e for _, e in sorted(ranked, reverse=True)[:kept]]
        torch.testing.assert_close(conditioning.codes[task], torch.stack([codes[e] for e in best]).mean(0))
        assert conditioning.selection[task]["episodes"] == kept and conditioning.selection[task]["of"] == 3
    online = conditioning.online()  # the task's elite code, whatever the agent does
    online.reset(torch.tensor([1, 0]), data["observation"][:2])
    online.observe(data["action"][:2], data["next", "reward"][:2], data["next", "observation"][:2])
    torch.testing.assert_close(online.current(), conditioning.codes[[1, 0]])


def test_one_hot_return_rank_is_the_id_and_the_episodes_rank_steered_to_the_elite_mean_rank():
    data, _ = three_episodes_per_task()
    conditioning = make_conditioning("one_hot_return_rank", num_tasks=2, data=data, elite_fraction=0.67)
    assert isinstance(conditioning, ReturnRankConditioning) and conditioning.dim == 3
    current, following = conditioning.contexts(data)
    torch.testing.assert_close(current, following)
    torch.testing.assert_close(current[:, :2], torch.nn.functional.one_hot(data["task_id"], 2).float())
    episode = data["global_episode"]
    returns = episode_discounted_return(data["next", "reward"].squeeze(-1), episode, data["step_count"])
    for task in (0, 1):
        ranked = sorted(episode[data["task_id"] == task].unique().tolist(), key=lambda e: float(returns[episode == e][0]))
        for rank, e in enumerate(ranked):  # 0, 0.5, 1 from the worst to the best episode
            assert current[episode == e, 2].eq(rank / 2).all()
    torch.testing.assert_close(conditioning.codes, torch.tensor([[1.0, 0.0, 0.75], [0.0, 1.0, 0.75]]))  # top 2
    online = conditioning.online()
    online.reset(torch.tensor([1]), data["observation"][:1])
    torch.testing.assert_close(online.current(), conditioning.codes[[1]])
    with pytest.raises(ValueError, match="episodes other than those they were ranked on"):
        conditioning.contexts(data[1:])


def test_one_hot_return_rank_embedding_is_the_rank_context_beside_the_episode_code_steered_to_one_elite():
    data, embedding = three_episodes_per_task()
    conditioning = make_conditioning("one_hot_return_rank_embedding", num_tasks=2, embedding=embedding, data=data,
                                     elite_fraction=0.34)
    assert isinstance(conditioning, ReturnRankEliteConditioning) and conditioning.dim == 2 + 1 + 4
    rank = make_conditioning("one_hot_return_rank", num_tasks=2, data=data, elite_fraction=0.34)
    code = make_conditioning("task_elite_embedding", num_tasks=2, embedding=embedding, data=data, elite_fraction=0.34)
    current, following = conditioning.contexts(data)
    torch.testing.assert_close(current, torch.cat([rank.contexts(data)[0], code.contexts(data)[0]], dim=1))
    torch.testing.assert_close(current, following)
    torch.testing.assert_close(conditioning.codes, torch.cat([rank.codes, code.codes], dim=1))
    assert conditioning.selection == rank.selection == code.selection  # one elite for both parts
    elite = current[:, 2] == 1.0  # the best episode of each task (top 1 of 3) has rank 1 and the elite code
    torch.testing.assert_close(current[elite, 3:], conditioning.codes[data["task_id"][elite], 3:])
    online = conditioning.online()
    online.reset(torch.tensor([1, 0]), data["observation"][:2])
    online.observe(data["action"][:2], data["next", "reward"][:2], data["next", "observation"][:2])
    torch.testing.assert_close(online.current(), conditioning.codes[[1, 0]])
    with pytest.raises(SrtdError, match=r"elite_fraction: missing"):
        make_conditioning("one_hot_return_rank_embedding", num_tasks=2, embedding=embedding, data=data)


def test_nearest_elite_embedding_gives_the_code_of_the_task_its_running_mean_z_is_nearest_without_its_id():
    data, embedding = three_episodes_per_task()
    conditioning = make_conditioning("nearest_elite_embedding", num_tasks=2, embedding=embedding, data=data,
                                     elite_fraction=0.34)
    assert isinstance(conditioning, NearestEliteConditioning) and conditioning.dim == 4
    elite = make_conditioning("task_elite_embedding", num_tasks=2, embedding=embedding, data=data, elite_fraction=0.34)
    torch.testing.assert_close(conditioning.contexts(data)[0], elite.contexts(data)[0])  # trained as the elite's
    torch.testing.assert_close(conditioning.codes, elite.codes)
    torch.testing.assert_close(conditioning.centroids, task_means(embedding, data, num_tasks=2))
    running = EpisodeMeanConditioning(embedding).contexts(data)[0]
    first = data["step_count"] == 0
    rows = first.nonzero().flatten()[[0, 3]]  # the first steps of an episode of each task
    online = conditioning.online()
    online.reset(torch.tensor([1, 1]), data["observation"][rows])  # the envs' ids are wrong on purpose: unread
    expected = torch.cdist(running[rows], conditioning.centroids).argmin(1)
    torch.testing.assert_close(online.current(), conditioning.codes[expected])
    online.observe(data["action"][rows], data["next", "reward"][rows], data["next", "observation"][rows])
    expected_next = torch.cdist(running[rows + 1], conditioning.centroids).argmin(1)
    torch.testing.assert_close(online.current(), conditioning.codes[expected_next], atol=1e-6, rtol=1e-5)
    report = online.report(["push", "pull"])
    assert report["per_task"]["pull"]["steps"] == 4 and set(report["per_task"]) == {"pull"}
    own = float((torch.cat([expected, expected_next]) == 1).float().mean())
    assert report["per_task"]["pull"]["nearest_is_own"] == own == report["mean_nearest_is_own"]


def test_a_steered_conditioning_needs_an_elite_fraction():
    data, _ = three_episodes_per_task()
    with pytest.raises(SrtdError, match=r"elite_fraction: missing"):
        make_conditioning("one_hot_return_rank", num_tasks=2, data=data)


def test_task_elite_embedding_refuses_a_fraction_outside_0_1():
    data, embedding = three_episodes_per_task()
    with pytest.raises(SrtdError, match=r"elite_fraction.*expected a fraction in \(0, 1\]"):
        make_conditioning("task_elite_embedding", num_tasks=2, embedding=embedding, data=data, elite_fraction=0.0)
    with pytest.raises(SrtdError, match=r"task 2 has no episodes"):
        make_conditioning("task_elite_embedding", num_tasks=3, embedding=embedding, data=data, elite_fraction=0.2)


def test_one_hot_is_the_identity_code():
    conditioning = OneHotConditioning(num_tasks=3)
    torch.testing.assert_close(conditioning.codes, torch.eye(3))


def test_an_embedding_conditioning_without_an_embedding_stage_is_refused():
    with pytest.raises(SrtdError, match="needs the method's embedding stage"):
        make_conditioning("one_hot_embedding", num_tasks=2)
    with pytest.raises(SrtdError, match="expected one of"):
        make_conditioning("onehot", num_tasks=2)
    _, data, embedding = two_task_data()
    with pytest.raises(ValueError, match=r"tasks \[2\] have no data"):
        task_means(embedding, data, num_tasks=3)
