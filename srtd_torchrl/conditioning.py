"""How the agent is told the task: the ``task_context`` key, in training and in evaluation.

A conditioning does two things with one rule: it gives every transition of the training data
its ``task_context`` for ``t`` and ``("next", "task_context")`` for ``t + 1`` (written once,
before the replay buffer is built), and it gives the evaluator a :class:`TaskContext` that
produces the same vector online. ``conf/method/<name>.yaml``'s ``conditioning`` names one:

- ``one_hot``: the task's one-hot id (the one-hot baselines);
- ``embedding``: SRTD/TE's ``z = q_theta(tau)`` of the agent's own last ``n`` steps
  (:class:`~srtd_torchrl.embedding.EmbeddingConditioning`);
- ``one_hot_embedding``: the one-hot id followed by ``z`` (an ablation: what ``z`` adds to a
  perfect task id);
- ``task_mean_embedding``: each task's mean training ``z``, a constant code per task, the same
  in training and evaluation (an ablation: ``z``'s task identity without its variation);
- ``episode_mean_embedding``: the mean of ``z`` over the episode so far, ``z_0 .. z_t``
  (:class:`EpisodeMeanConditioning`): a label-free way to keep ``z``'s task identity and
  average away its step-to-step part;
- ``task_elite_embedding``: trained on each episode's mean ``z``, evaluated on the task's *elite*
  code, the mean episode code of its highest-return episodes (:class:`EliteEpisodeConditioning`):
  the agent learns a policy per kind of episode and is told, online, to act as the best ones did.
  Its online context is on purpose not the one its own steps would give;
- ``one_hot_return_rank``: the one-hot id followed by the episode's return rank in its task
  (0 the worst, 1 the best), evaluated on the mean rank of the same elite episodes
  (:class:`ReturnRankConditioning`): the same steering with no ``z``, for one-hot agents (the
  control that says whether ``z``'s code adds anything to a quality label);
- ``one_hot_return_rank_embedding``: ``one_hot_return_rank``'s context followed by
  ``task_elite_embedding``'s, both steered to the same elite episodes
  (:class:`ReturnRankEliteConditioning`): whether ``z``'s episode code adds anything to the id and
  a return label together;
- ``nearest_elite_embedding``: ``task_elite_embedding`` with no task id online
  (:class:`NearestEliteConditioning`): each step, the elite code of the task whose mean ``z`` lies
  nearest the mean of the agent's own ``z`` over the episode so far.

``embedding`` .. ``task_elite_embedding`` and ``one_hot_return_rank_embedding`` need the method's
embedding stage. ``embedding``,
``episode_mean_embedding`` and ``nearest_elite_embedding`` need no task id online, so only they can meet
unseen tasks (zero-shot; the last gives an unseen task the elite code of the seen task it looks like).

Example:
    >>> import torch
    >>> from tensordict import TensorDict
    >>> data = TensorDict({"task_id": torch.tensor([0, 2])}, [2])
    >>> OneHotConditioning(num_tasks=3).annotate(data)
    >>> data["next", "task_context"].tolist()
    [[1.0, 0.0, 0.0], [0.0, 0.0, 1.0]]
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from typing import Protocol

import torch
from tensordict import TensorDictBase

from srtd_torchrl.data.quality import episode_discounted_return
from srtd_torchrl.data.samplers import episode_ids, transition_episode_bounds
from srtd_torchrl.modules import TASK_CONTEXT

EMBEDDING_CONDITIONINGS = ("embedding", "one_hot_embedding", "task_mean_embedding", "episode_mean_embedding",
                           "task_elite_embedding", "one_hot_return_rank_embedding",
                           "nearest_elite_embedding")  # built from the stage's z
CONDITIONINGS = ("one_hot", *EMBEDDING_CONDITIONINGS, "one_hot_return_rank")
LABEL_FREE_CONDITIONINGS = ("embedding", "episode_mean_embedding",
                            "nearest_elite_embedding")  # no task id online: these can meet unseen tasks
STEERED_CONDITIONINGS = ("task_elite_embedding", "one_hot_return_rank", "one_hot_return_rank_embedding",
                         "nearest_elite_embedding")  # online: the elite episodes' context


class TaskContext(Protocol):
    """Online ``task_context`` for a batch of envs, one per row."""

    def reset(self, task_ids: torch.Tensor, observation: torch.Tensor) -> None:
        """New episodes start in every row."""

    def current(self) -> torch.Tensor:
        """``[B, context_dim]`` for the observation the agent is about to act on."""

    def observe(self, action: torch.Tensor, reward: torch.Tensor, next_observation: torch.Tensor) -> None:
        """The step each row just took."""


class Conditioning(ABC):
    """The rule a conditioning follows: ``contexts`` for the data, ``online`` for evaluation."""

    dim: int

    @abstractmethod
    def contexts(self, data: TensorDictBase) -> tuple[torch.Tensor, torch.Tensor]:
        """``(task_context at t, task_context at t + 1)``, ``[N, dim]`` each, for every transition of ``data``."""

    @abstractmethod
    def online(self) -> TaskContext:
        """A fresh online context for evaluation."""

    def annotate(self, data: TensorDictBase) -> None:
        """Write ``task_context`` and ``("next", "task_context")`` into ``data`` in place."""
        current, following = self.contexts(data)
        data.set(TASK_CONTEXT, current)
        data.set(("next", TASK_CONTEXT), following)


class TaskCodeConditioning(Conditioning):
    """``task_context = codes[task_id]``: a fixed code per task, the same at ``t`` and ``t + 1``.

    Args:
        codes: ``[num_tasks, dim]``, one row per task.
    """

    def __init__(self, codes: torch.Tensor) -> None:
        self.codes = codes.detach().to(torch.float32)
        self.dim = self.codes.shape[1]

    def encode(self, task_id: torch.Tensor) -> torch.Tensor:
        return self.codes[task_id.long()]

    def contexts(self, data: TensorDictBase) -> tuple[torch.Tensor, torch.Tensor]:
        code = self.encode(data.get("task_id"))
        return code, code.clone()

    def online(self) -> TaskContext:
        return _TaskCodeContext(self)


class OneHotConditioning(TaskCodeConditioning):
    """``task_context = one_hot(task_id)`` (the one-hot baselines)."""

    def __init__(self, *, num_tasks: int) -> None:
        super().__init__(torch.eye(num_tasks))


class ConcatConditioning(Conditioning):
    """Several conditionings' contexts side by side, in the order given."""

    def __init__(self, *parts: Conditioning) -> None:
        self.parts = parts
        self.dim = sum(part.dim for part in parts)

    def contexts(self, data: TensorDictBase) -> tuple[torch.Tensor, torch.Tensor]:
        pairs = [part.contexts(data) for part in self.parts]
        return torch.cat([c for c, _ in pairs], dim=-1), torch.cat([f for _, f in pairs], dim=-1)

    def online(self) -> TaskContext:
        return _ConcatContext([part.online() for part in self.parts])


class EpisodeMeanConditioning(Conditioning):
    """``task_context`` at ``t`` = the mean of ``inner``'s context over the episode's steps ``0 .. t``.

    Causal and label-free: the evaluator keeps a running sum per env. Episodes must be contiguous
    and in time order, as the embedding's windows already need. Sums are taken in float64, so the
    data's prefix sums and the evaluator's running sums agree to float32's last bit or so.

    Args:
        inner: the per-step conditioning averaged (SRTD's :class:`~srtd_torchrl.embedding.EmbeddingConditioning`).
    """

    def __init__(self, inner: Conditioning) -> None:
        self.inner = inner
        self.dim = inner.dim

    def contexts(self, data: TensorDictBase) -> tuple[torch.Tensor, torch.Tensor]:
        current, following = (part.to(torch.float64) for part in self.inner.contexts(data))
        start, _ = transition_episode_bounds(data)
        prefix = torch.cat([current.new_zeros(1, self.dim), current.cumsum(0)])
        position = torch.arange(len(start))
        total = prefix[position + 1] - prefix[start]  # z_start .. z_t
        steps = (position - start + 1).unsqueeze(1).to(torch.float64)
        return (total / steps).to(torch.float32), ((total + following) / (steps + 1)).to(torch.float32)

    def online(self) -> TaskContext:
        return _EpisodeMeanContext(self.inner.online())


class EliteEpisodeConditioning(Conditioning):
    """Trained on each episode's code, evaluated on its task's elite code.

    In the data, every transition's ``task_context`` (at ``t`` and ``t + 1``) is its episode's code:
    the mean of ``inner``'s context over the whole episode. Online, each env gets its task's elite
    code: the mean code of the task's ``elite_fraction`` highest-return episodes (discounted return,
    the same ranking as SRTD's ``R``; at least one episode). The agent so learns to act as each kind
    of episode did, and is asked to act as the task's best ones did (a return-conditioned policy's
    target, given as a code). Like ``one_hot``, it needs the task id online.

    Args:
        inner: the per-step conditioning averaged (SRTD's :class:`~srtd_torchrl.embedding.EmbeddingConditioning`).
        data: the training data the elite codes are chosen from (``task_id``, ``("next", "reward")``,
            ``step_count`` and episode ids).

    Keyword Args:
        num_tasks: tasks of the suite; each needs episodes in ``data``.
        elite_fraction: the share of each task's episodes, by return, that make its elite code (0, 1].
        gamma: the return's discount.

    Example (with the one-hot id as the per-step context, each code is its task's one-hot):
        >>> from tensordict import TensorDict
        >>> data = TensorDict({"task_id": torch.tensor([0, 0, 1, 1]), "episode": torch.tensor([0, 1, 2, 3]),
        ...                    "step_count": torch.tensor([0, 0, 0, 0]),
        ...                    "next": {"reward": torch.tensor([[0.0], [1.0], [2.0], [0.0]])}}, [4])
        >>> EliteEpisodeConditioning(OneHotConditioning(num_tasks=2), data, num_tasks=2, elite_fraction=0.5).codes
        tensor([[1., 0.],
                [0., 1.]])
    """

    def __init__(self, inner: Conditioning, data: TensorDictBase, *, num_tasks: int, elite_fraction: float = 0.2,
                 gamma: float = 0.99) -> None:
        self.inner, self.dim = inner, inner.dim
        self.episodes = EliteEpisodes(data, num_tasks=num_tasks, elite_fraction=elite_fraction, gamma=gamma)
        self.selection = self.episodes.selection
        running, _ = EpisodeMeanConditioning(inner).contexts(data)  # at an episode's last step: its whole mean
        _, end = transition_episode_bounds(data)
        self.episode_code = running[end[self.episodes.first]]  # [E, dim]
        self.codes = torch.stack([self.episode_code[best].mean(0) for best in self.episodes.elite])

    def contexts(self, data: TensorDictBase) -> tuple[torch.Tensor, torch.Tensor]:
        code = self.episodes.per_transition(self.episode_code, data)
        return code, code.clone()

    def online(self) -> TaskContext:
        return _TaskCodeContext(TaskCodeConditioning(self.codes))


class EliteEpisodes:
    """Each task's episodes ranked by discounted return, and its ``elite_fraction`` best (at least one).

    Attributes:
        first: ``[E]`` the first transition of every episode, in storage order.
        rank: ``[E]`` each episode's return rank in its task, 0 the worst and 1 the best (ties by order).
        elite: per task, the indices into ``first`` of its elite episodes.
        selection: per task, how many episodes are elite, of how many, and their mean return against all's.
    """

    def __init__(self, data: TensorDictBase, *, num_tasks: int, elite_fraction: float, gamma: float = 0.99) -> None:
        if not 0.0 < elite_fraction <= 1.0:
            raise ValueError(f"elite_fraction: got {elite_fraction}, expected a fraction in (0, 1]")
        start, _ = transition_episode_bounds(data)
        self.first = torch.unique(start)
        task_id = data.get("task_id").long()[self.first]
        returns = episode_discounted_return(data.get(("next", "reward")).squeeze(-1).double(), episode_ids(data),
                                            data.get("step_count"), gamma=gamma)[self.first]
        self.rank = torch.empty(len(self.first), dtype=torch.float64)
        self.elite: list[torch.Tensor] = []
        self.selection: dict[int, dict[str, float]] = {}
        for task in range(num_tasks):
            rows = (task_id == task).nonzero().flatten()
            if len(rows) == 0:
                raise ValueError(f"elite episodes: task {task} has no episodes")
            ranked = rows[returns[rows].argsort(descending=True, stable=True)]  # best first
            self.rank[ranked] = 1.0 - torch.arange(len(rows), dtype=torch.float64) / max(len(rows) - 1, 1)
            keep = max(1, round(elite_fraction * len(rows)))
            self.elite.append(ranked[:keep])
            self.selection[task] = {"episodes": keep, "of": len(rows), "mean_return": float(returns[rows].mean()),
                                    "elite_return": float(returns[ranked[:keep]].mean())}

    def per_transition(self, values: torch.Tensor, data: TensorDictBase) -> torch.Tensor:
        """``values[E]`` of each episode, repeated for its transitions of ``data``."""
        start, _ = transition_episode_bounds(data)
        position = torch.searchsorted(self.first, start).clamp_max(len(self.first) - 1)
        if not torch.equal(self.first[position], start):
            raise ValueError("elite episodes: asked for episodes other than those they were ranked on")
        return values[position]


class ReturnRankConditioning(Conditioning):
    """``one_hot(task_id)`` followed by the episode's return rank in its task; online, the elite episodes' mean rank.

    The quality-steering of :class:`EliteEpisodeConditioning` without ``z``: the agent learns how each rank of
    episode acted, then is asked to act as its task's ``elite_fraction`` best episodes did.

    Args:
        data: the training data the ranks are read from (``task_id``, ``("next", "reward")``, ``step_count``).

    Keyword Args:
        num_tasks: tasks of the suite; each needs episodes in ``data``.
        elite_fraction: the share of each task's episodes, by return, whose mean rank is the online target.
        gamma: the return's discount.

    Example:
        >>> from tensordict import TensorDict
        >>> data = TensorDict({"task_id": torch.tensor([0, 0, 0]), "episode": torch.tensor([0, 1, 2]),
        ...                    "step_count": torch.tensor([0, 0, 0]),
        ...                    "next": {"reward": torch.tensor([[0.5], [0.0], [1.0]])}}, [3])
        >>> conditioning = ReturnRankConditioning(data, num_tasks=1, elite_fraction=0.34)
        >>> conditioning.contexts(data)[0][:, 1].tolist(), conditioning.codes.tolist()
        ([0.5, 0.0, 1.0], [[1.0, 1.0]])
    """

    def __init__(self, data: TensorDictBase, *, num_tasks: int, elite_fraction: float = 0.2,
                 gamma: float = 0.99) -> None:
        self.one_hot = OneHotConditioning(num_tasks=num_tasks)
        self.dim = num_tasks + 1
        self.episodes = EliteEpisodes(data, num_tasks=num_tasks, elite_fraction=elite_fraction, gamma=gamma)
        self.selection = self.episodes.selection
        target = torch.stack([self.episodes.rank[best].mean() for best in self.episodes.elite]).to(torch.float32)
        self.codes = torch.cat([self.one_hot.codes, target.unsqueeze(1)], dim=1)

    def contexts(self, data: TensorDictBase) -> tuple[torch.Tensor, torch.Tensor]:
        rank = self.episodes.per_transition(self.episodes.rank, data).to(torch.float32).unsqueeze(1)
        code = torch.cat([self.one_hot.encode(data.get("task_id")), rank], dim=1)
        return code, code.clone()

    def online(self) -> TaskContext:
        return _TaskCodeContext(TaskCodeConditioning(self.codes))


class ReturnRankEliteConditioning(ConcatConditioning):
    """:class:`ReturnRankConditioning`'s context followed by :class:`EliteEpisodeConditioning`'s, steered alike.

    ``one_hot(task_id)``, the episode's return rank and its code; online, the task's one-hot, its elite episodes'
    mean rank and their mean code. Both parts rank the same episodes the same way, so the elite is one set.
    Beside ``one_hot_return_rank`` it says whether ``z``'s episode code adds anything to a return label.

    Args:
        inner: the per-step conditioning whose episode means are the codes (SRTD's ``z``).
        data: the training data the ranks and codes are read from.

    Keyword Args:
        num_tasks: tasks of the suite; each needs episodes in ``data``.
        elite_fraction: the share of each task's episodes, by return, that make its online context.
        gamma: the return's discount.

    Example (with the one-hot id as the per-step context):
        >>> from tensordict import TensorDict
        >>> data = TensorDict({"task_id": torch.tensor([0, 0]), "episode": torch.tensor([0, 1]),
        ...                    "step_count": torch.tensor([0, 0]),
        ...                    "next": {"reward": torch.tensor([[0.0], [1.0]])}}, [2])
        >>> conditioning = ReturnRankEliteConditioning(OneHotConditioning(num_tasks=1), data, num_tasks=1,
        ...                                            elite_fraction=0.5)
        >>> conditioning.contexts(data)[0].tolist(), conditioning.codes.tolist()
        ([[1.0, 0.0, 1.0], [1.0, 1.0, 1.0]], [[1.0, 1.0, 1.0]])
    """

    def __init__(self, inner: Conditioning, data: TensorDictBase, *, num_tasks: int, elite_fraction: float = 0.2,
                 gamma: float = 0.99) -> None:
        rank = ReturnRankConditioning(data, num_tasks=num_tasks, elite_fraction=elite_fraction, gamma=gamma)
        code = EliteEpisodeConditioning(inner, data, num_tasks=num_tasks, elite_fraction=elite_fraction, gamma=gamma)
        super().__init__(rank, code)
        self.selection = rank.selection
        self.codes = torch.cat([rank.codes, code.codes], dim=1)


class NearestEliteConditioning(Conditioning):
    """:class:`EliteEpisodeConditioning` with no task id online: the code of the task its ``z`` is nearest.

    In the data, every transition's context is its episode's code, as in :class:`EliteEpisodeConditioning`. Online,
    at every step, the running mean of ``inner``'s context over the episode so far (:class:`EpisodeMeanConditioning`)
    picks the task whose training centroid (its mean training context, :func:`task_means`: its mean ``z``) is nearest
    in Euclidean distance, and the agent is given that task's elite code. An env's own task id is never read, so
    the agent can meet unseen tasks; the context records which task it picked at each step
    (:meth:`NearestEliteContext.report`).

    Args:
        inner: the per-step conditioning (SRTD's :class:`~srtd_torchrl.embedding.EmbeddingConditioning`).
        data: the training data the codes and centroids are read from.

    Keyword Args:
        num_tasks: tasks of the suite; each needs episodes in ``data``.
        elite_fraction: the share of each task's episodes, by return, that make its elite code.
        gamma: the return's discount.

    Example (with the one-hot id as the per-step context, each task's centroid and code are its one-hot):
        >>> from tensordict import TensorDict
        >>> data = TensorDict({"task_id": torch.tensor([0, 1]), "episode": torch.tensor([0, 1]),
        ...                    "step_count": torch.tensor([0, 0]), "next": {"reward": torch.zeros(2, 1)}}, [2])
        >>> conditioning = NearestEliteConditioning(OneHotConditioning(num_tasks=2), data, num_tasks=2)
        >>> conditioning.centroids.tolist(), conditioning.codes.tolist()
        ([[1.0, 0.0], [0.0, 1.0]], [[1.0, 0.0], [0.0, 1.0]])
    """

    def __init__(self, inner: Conditioning, data: TensorDictBase, *, num_tasks: int, elite_fraction: float = 0.2,
                 gamma: float = 0.99) -> None:
        self.elite = EliteEpisodeConditioning(inner, data, num_tasks=num_tasks, elite_fraction=elite_fraction,
                                              gamma=gamma)
        self.inner, self.dim, self.codes, self.selection = inner, inner.dim, self.elite.codes, self.elite.selection
        self.centroids = task_means(self.elite, data, num_tasks=num_tasks)  # = each task's mean z, not encoded again

    def contexts(self, data: TensorDictBase) -> tuple[torch.Tensor, torch.Tensor]:
        return self.elite.contexts(data)

    def online(self) -> NearestEliteContext:
        return NearestEliteContext(EpisodeMeanConditioning(self.inner).online(), centroids=self.centroids,
                                   codes=self.codes)


class NearestEliteContext:
    """Online context of :class:`NearestEliteConditioning`; keeps, per step, each env's task and the task it picked."""

    def __init__(self, running: TaskContext, *, centroids: torch.Tensor, codes: torch.Tensor) -> None:
        self.running, self.centroids, self.codes = running, centroids, codes
        self.picks: list[tuple[torch.Tensor, torch.Tensor]] = []
        self._task_ids: torch.Tensor | None = None

    def reset(self, task_ids: torch.Tensor, observation: torch.Tensor) -> None:
        self._task_ids = task_ids.clone()  # for the report only: the context never reads it
        self.running.reset(task_ids, observation)

    def current(self) -> torch.Tensor:
        mean = self.running.current()
        picked = torch.cdist(mean, self.centroids.to(mean)).argmin(1)
        self.picks.append((self._task_ids.to(picked.device), picked))
        return self.codes.to(mean)[picked]

    def observe(self, action: torch.Tensor, reward: torch.Tensor, next_observation: torch.Tensor) -> None:
        self.running.observe(action, reward, next_observation)

    def report(self, names: list[str]) -> dict[str, object]:
        """For an evaluation on the training suite (``names`` its tasks), per task: the share of its steps whose
        running mean was nearest its own task's centroid (so it was given its own elite code), the task picked most
        often and the steps; and the shares' mean."""
        own = torch.cat([task for task, _ in self.picks]).long().cpu()
        picked = torch.cat([chosen for _, chosen in self.picks]).cpu()
        per_task = {}
        for task in own.unique().tolist():
            chosen = picked[own == task]
            per_task[names[task]] = {"nearest_is_own": float((chosen == task).float().mean()),
                                     "most_picked": names[int(chosen.mode().values)], "steps": len(chosen)}
        shares = [v["nearest_is_own"] for v in per_task.values()]
        return {"per_task": per_task, "mean_nearest_is_own": sum(shares) / len(shares) if shares else None}


def task_means(conditioning: Conditioning, data: TensorDictBase, *, num_tasks: int) -> torch.Tensor:
    """``[num_tasks, dim]``: the mean of ``conditioning``'s context over each task's transitions in ``data``."""
    current, _ = conditioning.contexts(data)
    task_id = data.get("task_id").long()
    counts = torch.bincount(task_id, minlength=num_tasks)
    if (counts == 0).any():
        raise ValueError(f"task_mean_embedding: tasks {counts.eq(0).nonzero().flatten().tolist()} have no data")
    sums = torch.zeros(num_tasks, current.shape[1]).index_add_(0, task_id, current)
    return sums / counts.unsqueeze(1)


def make_conditioning(name: str, *, num_tasks: int, embedding: Conditioning | None = None,
                      data: TensorDictBase | None = None, elite_fraction: float | None = None) -> Conditioning:
    """The conditioning a method's config names; ``embedding`` (and, for task or elite codes, ``data`` and
    ``elite_fraction``) where it needs them."""
    from srtd_torchrl.errors import SrtdError

    if name not in CONDITIONINGS:
        raise SrtdError("conf/method", "conditioning", f"got {name!r}, expected one of {CONDITIONINGS}")
    if name == "one_hot":
        return OneHotConditioning(num_tasks=num_tasks)
    if name == "one_hot_return_rank":
        return _steered(ReturnRankConditioning, data, num_tasks=num_tasks, elite_fraction=elite_fraction)
    if embedding is None:
        raise SrtdError("conf/method", "conditioning", f"{name!r} needs the method's embedding stage (te, srtd, "
                        "srtd_id, srtd_hca); a one-hot method takes 'one_hot'")
    if name == "embedding":
        return embedding
    if name == "one_hot_embedding":
        return ConcatConditioning(OneHotConditioning(num_tasks=num_tasks), embedding)
    if name == "episode_mean_embedding":
        return EpisodeMeanConditioning(embedding)
    if name == "task_elite_embedding":
        return _steered(EliteEpisodeConditioning, embedding, data, num_tasks=num_tasks, elite_fraction=elite_fraction)
    if name == "one_hot_return_rank_embedding":
        return _steered(ReturnRankEliteConditioning, embedding, data, num_tasks=num_tasks,
                        elite_fraction=elite_fraction)
    if name == "nearest_elite_embedding":
        return _steered(NearestEliteConditioning, embedding, data, num_tasks=num_tasks, elite_fraction=elite_fraction)
    return TaskCodeConditioning(task_means(embedding, data, num_tasks=num_tasks))


def _steered(kind: type[Conditioning], *args: object, num_tasks: int, elite_fraction: float | None) -> Conditioning:
    """A conditioning steered to the elite episodes, its refusals as the config's errors."""
    from srtd_torchrl.errors import SrtdError

    if elite_fraction is None:
        raise SrtdError("conf/method", "elite_fraction", "missing: the steered conditionings "
                        f"{list(STEERED_CONDITIONINGS)} need it (e.g. +method.elite_fraction=0.2)")
    try:
        return kind(*args, num_tasks=num_tasks, elite_fraction=elite_fraction)
    except ValueError as err:
        raise SrtdError("conf/method", "elite_fraction" if "elite_fraction" in str(err) else "conditioning",
                        str(err)) from None


class _TaskCodeContext:
    def __init__(self, conditioning: TaskCodeConditioning) -> None:
        self.conditioning = conditioning
        self.value: torch.Tensor | None = None

    def reset(self, task_ids: torch.Tensor, observation: torch.Tensor) -> None:
        self.value = self.conditioning.encode(task_ids)

    def current(self) -> torch.Tensor:
        return self.value

    def observe(self, action: torch.Tensor, reward: torch.Tensor, next_observation: torch.Tensor) -> None:
        pass


class _ConcatContext:
    def __init__(self, parts: list[TaskContext]) -> None:
        self.parts = parts

    def reset(self, task_ids: torch.Tensor, observation: torch.Tensor) -> None:
        for part in self.parts:
            part.reset(task_ids, observation)

    def current(self) -> torch.Tensor:
        return torch.cat([part.current() for part in self.parts], dim=-1)

    def observe(self, action: torch.Tensor, reward: torch.Tensor, next_observation: torch.Tensor) -> None:
        for part in self.parts:
            part.observe(action, reward, next_observation)


class _EpisodeMeanContext:
    def __init__(self, inner: TaskContext) -> None:
        self.inner = inner

    def reset(self, task_ids: torch.Tensor, observation: torch.Tensor) -> None:
        self.inner.reset(task_ids, observation)
        self.total, self.steps = self.inner.current().to(torch.float64), 1

    def current(self) -> torch.Tensor:
        return (self.total / self.steps).to(torch.float32)

    def observe(self, action: torch.Tensor, reward: torch.Tensor, next_observation: torch.Tensor) -> None:
        self.inner.observe(action, reward, next_observation)
        self.total, self.steps = self.total + self.inner.current().to(torch.float64), self.steps + 1
