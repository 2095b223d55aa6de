"""What a task embedding carries, measured on transitions held out from each probe's fit.

* **Task probes**: a multinomial logistic regression predicts the task id from ``z``, from the
  observation ``s``, and from ``s ++ z``. It is fit on a seeded ``1 - holdout`` share of the
  transitions and scored on the rest; chance is one over the number of tasks. One-hot methods
  get the task id for free, so ``z`` alone near chance says the agent must find the task in ``s``.
* **Copycat check**: a ridge regression predicts the previous action ``a_{t-1}`` from ``z``
  (R^2 on held-out transitions that have one). An encoder of the last ``n`` steps that mostly
  copies the last action encodes the behaviour, not the task.

Example:
    >>> import torch
    >>> from tensordict import TensorDict
    >>> g = torch.Generator().manual_seed(0)
    >>> task = torch.arange(400) // 100
    >>> data = TensorDict({"observation": torch.randn(400, 3, generator=g), "action": torch.rand(400, 2) * 2 - 1,
    ...                    "task_id": task, "step_count": torch.arange(400) % 10}, [400])
    >>> report = embedding_diagnostics(data, z=torch.nn.functional.one_hot(task).float(), seed=0)
    >>> report["task_probe_accuracy"]["z"], report["chance"]
    (1.0, 0.25)
"""

from __future__ import annotations

from typing import Any

import numpy as np
import torch
from tensordict import TensorDictBase


def embedding_diagnostics(data: TensorDictBase, *, z: torch.Tensor, seed: int, holdout: float = 0.25,
                          max_rows: int = 20_000) -> dict[str, Any]:
    """Task probes and the copycat check of ``z`` ``[N, latent]`` (one row per transition of ``data``), on
    at most ``max_rows`` seeded transitions."""
    from threadpoolctl import threadpool_limits

    picked = torch.randperm(data.batch_size[0], generator=torch.Generator().manual_seed(seed))[:max_rows]
    z, observation = z[picked].numpy(), data.get("observation")[picked].numpy()
    task = data.get("task_id")[picked].numpy()
    previous, has_previous = _previous_action(data)
    rng = np.random.default_rng(seed)
    # one OpenMP thread, as srtd-embed-map's t-SNE: scikit-learn's and PyTorch's runtimes stall each other
    with threadpool_limits(1, user_api="openmp"):
        probes = {name: _probe(features, task, rng=rng, holdout=holdout)
                  for name, features in (("z", z), ("observation", observation),
                                         ("observation_and_z", np.concatenate([observation, z], axis=1)))}
        rows = has_previous[picked].numpy()
        copycat = _copycat_r2(z[rows], previous[picked][rows].numpy(), rng=rng, holdout=holdout)
    return {"task_probe_accuracy": probes, "chance": 1.0 / len(np.unique(task)), "copycat_r2": copycat,
            "rows": len(picked), "holdout": holdout}


def _previous_action(data: TensorDictBase) -> tuple[torch.Tensor, torch.Tensor]:
    """``a_{t-1}`` for every transition, and whether it has one: not an episode's first step (episodes are
    stored step after step, so the row before a later step is its previous step)."""
    return torch.roll(data.get("action"), 1, dims=0), data.get("step_count") > 0


def _split(n: int, *, rng: np.random.Generator, holdout: float) -> tuple[np.ndarray, np.ndarray]:
    order = rng.permutation(n)
    cut = max(1, int(round(n * (1 - holdout))))
    return order[:cut], order[cut:]


def _probe(features: np.ndarray, labels: np.ndarray, *, rng: np.random.Generator, holdout: float) -> float:
    from sklearn.linear_model import LogisticRegression
    from sklearn.pipeline import make_pipeline
    from sklearn.preprocessing import StandardScaler

    fit, held = _split(len(labels), rng=rng, holdout=holdout)
    if len(np.unique(labels[fit])) < 2:  # one task: nothing to tell apart
        return 1.0
    model = make_pipeline(StandardScaler(), LogisticRegression(max_iter=1000))
    model.fit(features[fit], labels[fit])
    return float(model.score(features[held], labels[held]))


def _copycat_r2(z: np.ndarray, previous: np.ndarray, *, rng: np.random.Generator, holdout: float) -> float | None:
    from sklearn.linear_model import Ridge

    if len(z) < 4:
        return None
    fit, held = _split(len(z), rng=rng, holdout=holdout)
    return float(Ridge(alpha=1.0).fit(z[fit], previous[fit]).score(z[held], previous[held]))
