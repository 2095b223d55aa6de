"""TD3+BC in JAX, fully jitted: the benchmark's reference for the authors' stack (their code is JAX).

The same update as ``plain_td3bc.py`` and the project's ``method=td3bc`` at the paper's settings:
3x256 ReLU networks, twin critics, Adam at 1e-4, policy delay 2, Polyak 0.005, alpha 2.5, a batch
drawn uniformly from an in-memory dataset inside the jitted step. It needs only ``jax`` and
``optax`` (not torch), so it runs from its own environment::

    python -m venv /tmp/jax && /tmp/jax/bin/pip install jax optax
    /tmp/jax/bin/python benchmarks/jax_td3bc.py --seconds 3

``throughput.py --jax-python /tmp/jax/bin/python`` adds it as the row ``jax_td3bc``, timed in
the rounds it interleaves with the other rows. As a row it answers on stdin/stdout: it prints its
batch size once built and warmed, then reads a number of seconds per line and prints the
updates/s of a block of that length (or, for ``matmul <seconds>``, the GFLOP/s of XLA's own
layer-shape product), until it reads an empty line.
"""

from __future__ import annotations

import argparse
import sys
import time

import jax
import jax.numpy as jnp
import optax

OBSERVATION, ACTION, HIDDEN = 39 + 10, 4, (256, 256, 256)  # MT10 observation ++ one-hot task


def init_mlp(key: jax.Array, sizes: list[int]) -> list[tuple[jax.Array, jax.Array]]:
    """He-normal weights (``[in, out]``) and zero biases."""
    keys = jax.random.split(key, len(sizes) - 1)
    return [(jax.random.normal(k, (fan_in, fan_out)) * jnp.sqrt(2.0 / fan_in), jnp.zeros(fan_out))
            for k, fan_in, fan_out in zip(keys, sizes[:-1], sizes[1:], strict=True)]


def mlp(params: list[tuple[jax.Array, jax.Array]], x: jax.Array) -> jax.Array:
    for weight, bias in params[:-1]:
        x = jax.nn.relu(x @ weight + bias)
    weight, bias = params[-1]
    return x @ weight + bias


def twin(params, x: jax.Array) -> jax.Array:
    """Both critics (parameters stacked on a leading axis of 2): ``[2, B, 1]``."""
    return jax.vmap(mlp, in_axes=(0, None))(params, x)


def critic_loss(critics, target_actor, target_critics, b: dict, noise: jax.Array, *, gamma: float) -> jax.Array:
    """``sum_k mean_b (Q_k(s, a) - y)^2``, ``y = r + gamma (1 - done) min_k Q'_k(s', clip(pi'(s') + noise, -1, 1))``."""
    next_action = jnp.clip(jnp.tanh(mlp(target_actor, b["next_observation"])) + noise, -1, 1)
    next_q = twin(target_critics, jnp.concatenate([b["next_observation"], next_action], -1)).min(0)
    target = jax.lax.stop_gradient(b["reward"] + gamma * b["not_done"] * next_q)
    q = twin(critics, jnp.concatenate([b["observation"], b["action"]], -1))
    return ((q - target) ** 2).mean(axis=(1, 2)).sum()


def actor_loss(actor, critics, b: dict, *, alpha: float) -> jax.Array:
    """``mean(-lambda Q_1(s, pi(s))) + mean((pi(s) - a)^2)``, ``lambda = alpha / mean|Q_1|`` held constant."""
    pi = jnp.tanh(mlp(actor, b["observation"]))
    first = jax.tree_util.tree_map(lambda p: jax.lax.stop_gradient(p[0]), critics)
    q = mlp(first, jnp.concatenate([b["observation"], pi], -1))
    lmbd = alpha / jax.lax.stop_gradient(jnp.abs(q).mean())
    return -lmbd * q.mean() + ((pi - b["action"]) ** 2).mean()


def make_learner(*, batch: int, size: int, seed: int = 0, lr: float = 1e-4, gamma: float = 0.99,
                 tau: float = 0.005, alpha: float = 2.5, policy_noise: float = 0.2, noise_clip: float = 0.5):
    """``(state, critic_step, full_step)``: ``full_step`` is a critic step, then the actor's and the targets'."""
    key = jax.random.PRNGKey(seed)
    k_data, k_actor, k_critic, k_state = jax.random.split(key, 4)
    d = jax.random.split(k_data, 5)
    data = {"observation": jax.random.normal(d[0], (size, OBSERVATION)),
            "action": jax.random.uniform(d[1], (size, ACTION), minval=-1, maxval=1),
            "next_observation": jax.random.normal(d[2], (size, OBSERVATION)),
            "reward": jax.random.normal(d[3], (size, 1)),
            "not_done": (jax.random.uniform(d[4], (size, 1)) > 0.005).astype(jnp.float32)}
    actor = init_mlp(k_actor, [OBSERVATION, *HIDDEN, ACTION])
    critics = jax.vmap(lambda k: init_mlp(k, [OBSERVATION + ACTION, *HIDDEN, 1]))(jax.random.split(k_critic, 2))
    optimizer = optax.adam(lr)
    copy = jax.tree_util.tree_map(jnp.copy, (actor, critics))  # own buffers: the steps donate the state
    state = {"actor": actor, "critics": critics, "target_actor": copy[0], "target_critics": copy[1],
             "actor_opt": optimizer.init(actor), "critic_opt": optimizer.init(critics), "key": k_state}

    def critic_update(state):
        key, k_index, k_noise = jax.random.split(state["key"], 3)
        b = jax.tree_util.tree_map(lambda x: x[jax.random.randint(k_index, (batch,), 0, size)], data)
        noise = jnp.clip(jax.random.normal(k_noise, b["action"].shape) * policy_noise, -noise_clip, noise_clip)
        grads = jax.grad(critic_loss)(state["critics"], state["target_actor"], state["target_critics"], b, noise,
                                      gamma=gamma)
        updates, critic_opt = optimizer.update(grads, state["critic_opt"])
        return {**state, "critics": optax.apply_updates(state["critics"], updates), "critic_opt": critic_opt,
                "key": key}, b

    def actor_update(state, b):
        grads = jax.grad(actor_loss)(state["actor"], state["critics"], b, alpha=alpha)
        updates, actor_opt = optimizer.update(grads, state["actor_opt"])
        actor = optax.apply_updates(state["actor"], updates)

        def polyak(target, online):
            return jax.tree_util.tree_map(lambda t, o: t + tau * (o - t), target, online)

        return {**state, "actor": actor, "actor_opt": actor_opt,
                "target_actor": polyak(state["target_actor"], actor),
                "target_critics": polyak(state["target_critics"], state["critics"])}

    critic_step = jax.jit(lambda s: critic_update(s)[0], donate_argnums=0)
    full_step = jax.jit(lambda s: actor_update(*critic_update(s)), donate_argnums=0)
    return state, critic_step, full_step


def matmul_gflops(m: int = 1280, k: int = 256, n: int = 256, *, seconds: float) -> float:
    """GFLOP/s of XLA's float32 ``[m, k] @ [k, n]`` (the layer shape of ``throughput.py``'s roof)."""
    a, b = jax.random.normal(jax.random.PRNGKey(0), (m, k)), jax.random.normal(jax.random.PRNGKey(1), (k, n))
    product = jax.jit(jnp.matmul)
    product(a, b).block_until_ready()
    done, start = 0, time.perf_counter()
    while done < 3 or time.perf_counter() - start < seconds:
        out = product(a, b)
        done += 1
    out.block_until_ready()
    return 2 * m * k * n * done / (time.perf_counter() - start) / 1e9


class Runner:
    """Alternates the two jitted steps (policy delay 2) and times blocks of updates."""

    def __init__(self, *, batch: int, size: int, warmup: int) -> None:
        self.state, self.critic_step, self.full_step = make_learner(batch=batch, size=size)
        self.updates = 0
        self.run(max(warmup, 2))

    def run(self, n: int) -> None:
        for _ in range(n):
            self.updates += 1
            self.state = self.full_step(self.state) if self.updates % 2 == 0 else self.critic_step(self.state)
        jax.block_until_ready(self.state)

    def time(self, seconds: float) -> float:
        """Updates/s over a block of at least ``seconds`` (blocks of 4 updates, then synchronized)."""
        done, start = 0, time.perf_counter()
        while done < 4 or time.perf_counter() - start < seconds:
            self.run(4)
            done += 4
        return done / (time.perf_counter() - start)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--batch", type=int, default=1280)
    parser.add_argument("--size", type=int, default=100_000, help="transitions in the in-memory dataset")
    parser.add_argument("--warmup", type=int, default=10)
    parser.add_argument("--seconds", type=float, default=3.0, help="one block of this length, then exit")
    parser.add_argument("--serve", action="store_true", help="answer throughput.py on stdin/stdout")
    args = parser.parse_args()
    runner = Runner(batch=args.batch, size=args.size, warmup=args.warmup)
    if not args.serve:
        print(f"jax {jax.__version__} TD3+BC at batch {args.batch}: {runner.time(args.seconds):.2f} updates/s")
        return
    print(args.batch, flush=True)
    for line in sys.stdin:
        if not line.strip():
            break
        command, _, seconds = line.rpartition(" ")
        rate = matmul_gflops(seconds=float(seconds)) if command == "matmul" else runner.time(float(seconds))
        print(f"{rate:.6f}", flush=True)


if __name__ == "__main__":
    main()
