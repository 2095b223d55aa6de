"""An MLP run in row blocks on threads gives PyTorch's values and gradients, and only where it applies."""

import importlib

import numpy as np
import pytest
import torch
from torch import nn

from srtd_torchrl.modules import EnsembleMLP, row_threads
from srtd_torchrl.modules.mlp import make_mlp
from srtd_torchrl.modules.row_threads import MIN_BLOCK_ROWS, mlp_over_row_blocks


@pytest.fixture
def threads():
    """Set the thread count for one test and put it back after."""
    before = torch.get_num_threads()
    yield torch.set_num_threads
    torch.set_num_threads(before)


def values_and_gradients(run, net: nn.Module, x: torch.Tensor) -> list[torch.Tensor]:
    x = x.detach().requires_grad_(x.requires_grad)
    net.zero_grad(set_to_none=True)
    y = run(x)
    (y.sin().sum()).backward()
    return [y.detach(), *([x.grad] if x.requires_grad else []), *(p.grad for p in net.parameters())]


def window_batch(batch: int, width: int = 4):
    """Windows of an embedding learner with 5-wide observations and 2-wide actions."""
    from tensordict import TensorDict

    g = torch.Generator().manual_seed(0)
    return TensorDict({"observation": torch.randn(batch, width, 5, generator=g),
                       "action": torch.rand(batch, width, 2, generator=g) * 2 - 1,
                       "window_mask": torch.ones(batch, width, dtype=torch.bool),
                       "quality": torch.rand(batch, width, 1, generator=g),
                       "next": {"observation": torch.randn(batch, width, 5, generator=g),
                                "reward": torch.randn(batch, width, 1, generator=g)}}, [batch, width])


def in_blocks(y: torch.Tensor) -> bool:
    """Whether the row blocks' function made ``y`` (or a view of it)."""
    node = y.grad_fn
    while type(node).__name__ in ("ViewBackward0", "ReshapeAliasBackward0", "UnsafeViewBackward0"):
        node = node.next_functions[0][0]
    return type(node).__name__ == "_RowBlocksMLPBackward"


@pytest.mark.parametrize("count", [1, 2, 3])
@pytest.mark.parametrize("input_grad", [True, False])
def test_values_and_gradients_are_pytorch_s(threads, count, input_grad):
    threads(count)
    torch.manual_seed(0)
    net = make_mlp(43, 4, hidden=(32, 32, 32))
    x = torch.randn(3 * 700 + 5, 43).requires_grad_(input_grad)  # blocks cut into parts and a remainder
    blocks = values_and_gradients(lambda v: mlp_over_row_blocks(net, v, min_block_rows=500), net, x)
    reference = values_and_gradients(net, net, x)
    assert len(blocks) == len(reference) == 1 + input_grad + 8
    for got, expected in zip(blocks, reference, strict=True):  # float32 rounding of sums over 2,105 rows
        torch.testing.assert_close(got, expected, rtol=1e-5, atol=1e-5 * float(expected.abs().max()))


@pytest.mark.parametrize("count", [1, 2])
@pytest.mark.parametrize("out_features", [1, 3])
@pytest.mark.parametrize("members, detach", [(None, False), (1, False), (None, True)], ids=["all", "first", "detached"])
def test_an_ensemble_s_values_and_gradients_are_pytorch_s(threads, count, out_features, members, detach):
    threads(count)
    torch.manual_seed(0)
    sizes = dict(members=2, in_features=7, out_features=out_features, hidden=(32, 32))
    blocks, reference = EnsembleMLP(**sizes, row_blocks=True), EnsembleMLP(**sizes)
    for bias in blocks.biases:  # each member's own (they start at zero)
        torch.nn.init.normal_(bias)
    reference.load_state_dict(blocks.state_dict())
    rows = 2 * 1024 + 5  # on two threads, two blocks of more than a part (PART_ROWS) each
    inputs = [torch.randn(rows, 5), torch.randn(rows, 2)]
    results = []
    for net in (blocks, reference):
        net.zero_grad(set_to_none=True)
        leaves = [x.detach().requires_grad_() for x in inputs]
        y = net(*leaves, members=members, detach=detach)
        y.sin().sum().backward()
        grads = [p.grad for p in net.parameters()]
        results.append((in_blocks(y), [y.detach(), *(x.grad for x in leaves), *grads]))
    (ran_in_blocks, got), (reference_in_blocks, expected) = results
    assert ran_in_blocks and not reference_in_blocks
    assert [g is None for g in got] == [g is None for g in expected] == [False] * 3 + [detach] * 6
    for a, b in zip(got, expected, strict=True):
        if b is not None:
            torch.testing.assert_close(a, b, rtol=1e-5, atol=1e-5 * float(b.abs().max()))


def test_a_one_wide_layer_s_input_gradient_is_blas_s_product_to_the_bit():
    """The critic's last layer goes back as an outer product (BLAS's ``K = 1`` product was 20x slower)."""
    rng = np.random.default_rng(0)
    g, weight = rng.standard_normal((640, 1), np.float32), rng.standard_normal((1, 256), np.float32)
    out = np.empty((640, 256), np.float32)
    assert np.array_equal(row_threads._times_weight(row_threads._Float32, g, weight, out=out), np.matmul(g, weight))
    assert np.array_equal(out, np.matmul(g, weight))
    wide = rng.standard_normal((640, 3), np.float32), rng.standard_normal((3, 256), np.float32)
    assert np.array_equal(row_threads._times_weight(row_threads._Float32, *wide), np.matmul(*wide))


@pytest.mark.parametrize("count", [1, 2])
def test_blocks_run_from_min_block_rows_per_thread(threads, count):
    threads(count)
    net = make_mlp(6, 3, hidden=(16,))
    for rows, expected in ((count * MIN_BLOCK_ROWS - 1, False), (count * MIN_BLOCK_ROWS, True)):
        y = mlp_over_row_blocks(net, torch.randn(rows, 6, requires_grad=True))
        assert in_blocks(y) == expected


def test_spinning_openmp_threads_keep_several_threads_on_pytorch_s_kernels(threads, monkeypatch):
    # a spinning OpenMP thread holds the core a helper needs (benchmarks/README.md: 0.58x); one thread has none
    monkeypatch.delenv("GOMP_SPINCOUNT", raising=False)
    monkeypatch.setenv("OMP_WAIT_POLICY", "ACTIVE")
    net = make_mlp(6, 3, hidden=(16,))
    for count, expected in ((2, False), (1, True)):
        threads(count)
        assert in_blocks(mlp_over_row_blocks(net, torch.randn(2 * MIN_BLOCK_ROWS, 6, requires_grad=True))) == expected


def test_the_blocks_run_and_repeat_exactly(threads, monkeypatch):
    threads(2)
    monkeypatch.setattr(row_threads, "PART_ROWS", 256)  # several parts per block
    torch.manual_seed(0)
    net = make_mlp(6, 3, hidden=(16, 16))
    x = torch.randn(2000, 6, requires_grad=True)
    y = mlp_over_row_blocks(net, x, min_block_rows=1000)
    assert type(y.grad_fn).__name__ == "_RowBlocksMLPBackward"
    first = values_and_gradients(lambda v: mlp_over_row_blocks(net, v, min_block_rows=1000), net, x)
    again = values_and_gradients(lambda v: mlp_over_row_blocks(net, v, min_block_rows=1000), net, x)
    assert all(torch.equal(a, b) for a, b in zip(first, again, strict=True))


@pytest.mark.parametrize("case", ["few rows", "not an MLP", "float64", "medium precision", "autocast"])
def test_pytorch_runs_what_the_blocks_do_not_apply_to(threads, case):
    threads(2)
    torch.manual_seed(0)
    net = make_mlp(6, 3, hidden=(16,)) if case != "not an MLP" else nn.Sequential(nn.Linear(6, 16), nn.Tanh(),
                                                                                  nn.Linear(16, 3))
    x = torch.randn(1999 if case == "few rows" else 4000, 6)
    if case == "float64":
        net, x = net.double(), x.double()
    before = torch.get_float32_matmul_precision()
    if case == "medium precision":
        torch.set_float32_matmul_precision("medium")
    try:
        with torch.autocast("cpu", dtype=torch.bfloat16, enabled=case == "autocast"):
            y = mlp_over_row_blocks(net, x.requires_grad_(), min_block_rows=1000)
    finally:
        torch.set_float32_matmul_precision(before)
    assert type(y.grad_fn).__name__ != "_RowBlocksMLPBackward"


def test_a_failing_block_raises_in_the_caller_and_the_pool_still_works():
    ran = []

    def fail():
        raise RuntimeError("a block failed")

    with pytest.raises(RuntimeError, match="a block failed"):
        row_threads._POOL.run([lambda: ran.append("here"), fail])
    row_threads._POOL.run([lambda: ran.append("here"), lambda: ran.append("helper")])
    assert sorted(ran) == ["helper", "here", "here"]


def test_without_gradients_it_gives_the_values(threads):
    threads(2)
    torch.manual_seed(0)
    net = make_mlp(6, 3, hidden=(16, 16))
    x = torch.randn(3000, 6)
    with torch.no_grad():
        y = mlp_over_row_blocks(net, x, min_block_rows=1000)
        torch.testing.assert_close(y, net(x), rtol=1e-5, atol=1e-5)
    assert not y.requires_grad


@pytest.mark.skipif(not hasattr(__import__("os"), "fork"), reason="needs fork")
def test_a_forked_child_makes_its_own_helpers(threads):
    import os

    threads(2)
    torch.manual_seed(0)
    net = make_mlp(6, 3, hidden=(16,))
    x = torch.randn(3000, 6)
    expected = mlp_over_row_blocks(net, x, min_block_rows=1000).detach()  # the parent's helpers exist now
    child = os.fork()
    if child == 0:  # the parent's helper threads are not here: with them the call would wait forever
        ok = torch.allclose(mlp_over_row_blocks(net, x, min_block_rows=1000), expected)
        os._exit(0 if ok else 1)
    for _ in range(600):
        pid, status = os.waitpid(child, os.WNOHANG)
        if pid:
            break
        __import__("time").sleep(0.05)
    else:
        os.kill(child, 9)
        os.waitpid(child, 0)
        pytest.fail("the forked child hung on the parent's helpers")
    assert os.waitstatus_to_exitcode(status) == 0


def test_a_second_derivative_is_refused(threads):
    threads(2)
    net = make_mlp(6, 3, hidden=(16,))
    x = torch.randn(3000, 6, requires_grad=True)
    (grad,) = torch.autograd.grad(mlp_over_row_blocks(net, x, min_block_rows=1000).square().sum(), x, create_graph=True)
    with pytest.raises(RuntimeError, match="once_differentiable"):
        grad.sum().backward()


def test_an_update_hands_pytorch_s_threads_to_the_blocks_and_gives_them_back(threads):
    threads(2)
    net = make_mlp(6, 3, hidden=(16,))
    seen = []
    with row_threads.row_block_step():
        net(torch.randn(8, 6))  # PyTorch's kernels: the threads stay
        seen.append((torch.get_num_threads(), row_threads.block_threads()))
        mlp_over_row_blocks(net, torch.randn(3000, 6), min_block_rows=1000)
        seen.append((torch.get_num_threads(), row_threads.block_threads()))
        with row_threads.row_block_step():  # a nested step is part of this one
            mlp_over_row_blocks(net, torch.randn(3000, 6), min_block_rows=1000)
        seen.append((torch.get_num_threads(), row_threads.block_threads()))
    assert seen == [(2, 2), (1, 2), (1, 2)] and torch.get_num_threads() == 2
    with pytest.raises(RuntimeError, match="in the update"), row_threads.row_block_step():
        mlp_over_row_blocks(net, torch.randn(3000, 6), min_block_rows=1000)
        raise RuntimeError("in the update")
    assert torch.get_num_threads() == 2


def test_work_is_shared_over_the_block_threads_only_where_they_own_the_cores(threads):
    import threading

    threads(2)
    net = make_mlp(6, 3, hidden=(16,))

    def names(share):
        return list(share), threading.current_thread().name, torch.is_grad_enabled()

    assert row_threads.map_over_threads(names, range(5)) == [([0, 1, 2, 3, 4], "MainThread", True)]
    with row_threads.row_block_step():
        assert len(row_threads.map_over_threads(names, range(5))) == 1  # nothing handed over yet
        mlp_over_row_blocks(net, torch.randn(3000, 6), min_block_rows=1000)
        with torch.no_grad():
            shares = row_threads.map_over_threads(names, range(5))
    assert [share for share, _, _ in shares] == [[0, 1], [2, 3, 4]]
    assert shares[0][1] == "MainThread" and shares[1][1] != "MainThread"
    assert [grad for _, _, grad in shares] == [False, False]  # the caller's grad mode, on the helper too


def test_the_embedding_learner_s_update_on_two_threads_does_not_depend_on_it(threads, monkeypatch):
    from srtd_torchrl.embedding import EmbeddingLearner

    mmd = importlib.import_module("srtd_torchrl.objectives.mmd")  # the package exports the function by that name
    threads(2)
    sizes = dict(observation_dim=5, action_dim=2, n=2, skill_hidden=(16, 16), task_hidden=(16,))
    td = window_batch(1100)  # every network in blocks on two threads, the MMD shared out over them
    shares = []  # (shares, PyTorch's threads) of each kernel sum

    def recording(fn, items):
        results = row_threads.map_over_threads(fn, items)
        shares.append((len(results), torch.get_num_threads()))
        return results

    monkeypatch.setattr(mmd, "map_over_threads", recording)
    results = []
    for row_blocks in (True, False):
        torch.manual_seed(0)
        learner = EmbeddingLearner(**sizes, row_blocks=row_blocks)
        torch.manual_seed(1)  # the MMD's prior draws
        losses = learner.update(td)
        params = list(learner.parameters())  # their gradients stay after the optimizer's step
        results.append(([losses[k] for k in sorted(losses.keys())], [p.grad for p in params], [p.detach() for p in params]))
        assert torch.get_num_threads() == 2
    assert shares == [(2, 1)] * 6 + [(1, 2)] * 6  # two latents, three kernel sums each
    for got, expected in zip(*(sum(run, []) for run in results), strict=True):
        torch.testing.assert_close(got, expected, rtol=1e-4, atol=1e-5)


def relative_error(got: torch.Tensor, expected: torch.Tensor) -> float:
    return float((got - expected).norm() / expected.norm())


@pytest.mark.parametrize("count", [1, 2])
def test_bfloat16_blocks_compute_autocast_s_forward_and_float32_gradient_sums(threads, count):
    threads(count)
    torch.manual_seed(0)
    net = make_mlp(43, 4, hidden=(64, 64, 64))
    x = torch.randn(2 * 700 + 5, 43, requires_grad=True)
    y = mlp_over_row_blocks(net, x, min_block_rows=500, products=torch.bfloat16)
    hidden = y.grad_fn.saved_tensors[1:4]  # the input, then the three ReLUs' outputs
    assert in_blocks(y) and all(t.dtype == torch.bfloat16 for t in hidden)  # half the bytes of float32's
    with torch.autocast("cpu", dtype=torch.bfloat16):  # PyTorch's own bfloat16 network: the same bits
        assert torch.equal(y, net(x).float())
    bf16 = values_and_gradients(lambda v: mlp_over_row_blocks(net, v, min_block_rows=500,
                                                              products=torch.bfloat16), net, x)
    reference = values_and_gradients(net, net, x)
    assert all(t.dtype == torch.float32 for t in bf16)
    errors = [relative_error(got, expected) for got, expected in zip(bf16, reference, strict=True)]
    assert max(errors) < 0.15  # bfloat16 operands through four layers: the input gradient is off most
    assert min(errors) > 1e-4  # and not float32's products (their error here is below 1e-6)
    with torch.autocast("cpu", dtype=torch.bfloat16):  # autocast's gradients, to the same order
        autocast = values_and_gradients(lambda v: net(v).float(), net, x)
    for got, other, expected in zip(bf16, autocast, reference, strict=True):
        assert relative_error(got, expected) < 2 * relative_error(other, expected) + 1e-4


def test_bfloat16_products_are_reproducible_and_leave_pytorch_s_threads(threads):
    threads(2)
    torch.manual_seed(0)
    net = make_mlp(6, 3, hidden=(32,))
    x = torch.randn(3000, 6, requires_grad=True)

    def run(v):
        return mlp_over_row_blocks(net, v, min_block_rows=1000, products=torch.bfloat16)

    first, again = values_and_gradients(run, net, x), values_and_gradients(run, net, x)
    assert in_blocks(run(x))
    for a, b in zip(first, again, strict=True):
        assert torch.equal(a, b)
    assert torch.get_num_threads() == 2


def test_small_batches_take_bfloat16_products_under_autocast():
    torch.manual_seed(0)
    net = make_mlp(6, 3, hidden=(32,))
    x = torch.randn(10, 6)
    y = mlp_over_row_blocks(net, x, products=torch.bfloat16)
    assert y.dtype == torch.float32 and not torch.equal(y, net(x))
    with torch.autocast("cpu", dtype=torch.bfloat16):
        torch.testing.assert_close(y, net(x).float())
    with pytest.raises(ValueError, match="products=torch.float16: expected torch.float32 or torch.bfloat16"):
        row_threads.mlp_with_products(net, x, products=torch.float16)


def test_a_second_forward_before_the_backward_keeps_the_first_s_activations(threads):
    threads(2)
    torch.manual_seed(0)
    net = make_mlp(6, 3, hidden=(32, 32))
    x1, x2 = torch.randn(3000, 6), torch.randn(3000, 6)

    def both(run):
        net.zero_grad(set_to_none=True)
        (run(x1).sin().sum() + run(x2).cos().sum()).backward()
        return [p.grad.clone() for p in net.parameters()]

    blocks = both(lambda v: mlp_over_row_blocks(net, v, min_block_rows=1000))
    for got, expected in zip(blocks, both(net), strict=True):
        torch.testing.assert_close(got, expected, rtol=1e-5, atol=1e-5 * float(expected.abs().max()))


def test_training_calls_write_their_activations_into_the_same_memory_each_update(threads):
    threads(2)
    net = make_mlp(6, 3, hidden=(512, 512))  # 6 MB of hidden activations per layer: kept
    x = torch.randn(3000, 6)

    def update() -> set[int]:
        y = mlp_over_row_blocks(net, x, min_block_rows=1000)
        pointers = {t.data_ptr() for t in y.grad_fn.saved_tensors[1:3]}  # the two hidden layers' outputs
        y.sum().backward()
        return pointers

    first = update()
    assert update() == first and len(first) == 2
    with torch.no_grad():  # an evaluation's call keeps nothing
        mlp_over_row_blocks(net, x, min_block_rows=1000)
    assert update() == first


@pytest.mark.parametrize("stacked", [False, True])
def test_a_block_s_first_rows_write_their_gradients_and_later_rows_add_theirs(stacked):
    rng = np.random.default_rng(0)
    widths = [5, 8, 3]
    weights = [rng.standard_normal((o, i)).astype(np.float32) for i, o in zip(widths[:-1], widths[1:], strict=True)]
    biases = [rng.standard_normal(o).astype(np.float32) for o in widths[1:]]
    x, g = rng.standard_normal((40, 5)).astype(np.float32), rng.standard_normal((40, 3)).astype(np.float32)
    outs = [np.empty((40, o), np.float32) for o in widths[1:]]
    row_threads.forward_layers(x, [w.T for w in weights], biases, outs)
    layout = (lambda w: w.T) if stacked else (lambda w: w)  # a stack member's [in, out], else nn.Linear's
    bias_shape = (lambda b: (1, *b.shape)) if stacked else (lambda b: b.shape)

    def gradients(parts, fill):
        sums = row_threads.LayerGradients(
            weights=[np.full(layout(w).shape, fill, np.float32) for w in weights],
            biases=[np.full(bias_shape(b), fill, np.float32) for b in biases], stacked=stacked,
            products=[None] * len(weights))
        for k, rows in enumerate(parts):
            sums.first = k == 0
            row_threads.backward_layers(g[rows], [x[rows], *(o[rows] for o in outs[:-1])], weights, sums=sums)
        return sums

    whole = gradients([slice(0, 40)], np.nan)  # written over whatever the buffers held
    split = gradients([slice(0, 15), slice(15, 40)], np.nan)
    relu = outs[0] > 0
    expected_first = layout((g @ weights[1] * relu).T @ x)
    for sums in (whole, split):
        np.testing.assert_allclose(sums.weights[0], expected_first, rtol=1e-5, atol=1e-5)
        np.testing.assert_allclose(sums.biases[1].reshape(-1), g.sum(0), rtol=1e-5, atol=1e-5)
    np.testing.assert_allclose(split.weights[1], whole.weights[1], rtol=1e-5, atol=1e-5)
    added = row_threads.LayerGradients(weights=[np.ones(layout(w).shape, np.float32) for w in weights],
                                       biases=[np.ones(bias_shape(b), np.float32) for b in biases], stacked=stacked,
                                       products=[None] * len(weights))
    row_threads.backward_layers(g, [x, *outs[:-1]], weights, sums=added)  # not first: added to what is there
    np.testing.assert_allclose(added.weights[0], expected_first + 1.0, rtol=1e-5, atol=1e-5)
