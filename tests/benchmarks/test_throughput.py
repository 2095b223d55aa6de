"""The throughput benchmark runs (tiny sizes) and writes its tables and JSON; it asserts no speed."""

import json
import statistics
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import torch
from tensordict import TensorDict
from threadpoolctl import threadpool_info

from srtd_torchrl.threads import wait_settings
from tests.torch_import_spy import policy_at_torch_import

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT / "benchmarks"))

import throughput  # noqa: E402
from flops import (  # noqa: E402
    cpu_model,
    cql_update_flops,
    embedding_update_flops,
    linear_flops,
    onednn_matmul_gflops,
    td3bc_update_flops,
)


def each_rounds_fraction(row: dict, report: dict, roof: str) -> list[float]:
    """A row's GFLOP/s in each round over the roof measured before that round."""
    return [row["gflop_per_update"] * rate / roofs[roof]
            for rate, roofs in zip(row["rounds"], report["roof_rounds"], strict=True)]


def test_benchmark_prints_tables_and_writes_json(tmp_path):
    done = subprocess.run(
        [sys.executable, str(ROOT / "benchmarks" / "throughput.py"), "--methods", "td3bc", "td3bc:bf16", "td3bc:matmul-medium", "td3bc_torchrl",
         "plain_td3bc", "cql", "plain_cql", "cql_torchrl", "srtd_pretrain", "softmod_td3bc", "softmod_td3bc_torchrl", "--rounds", "2", "--seconds", "0.05", "--warmup", "0", "--batch", "32", "--peak-seconds", "0.1",
         "--output-dir", str(tmp_path)],
        capture_output=True, text=True, timeout=300,
    )
    assert done.returncode == 0, done.stderr[-2000:]
    assert "| td3bc_torchrl | 32 |" in done.stdout and "1.00x (td3bc_torchrl)" in done.stdout
    assert "| transitions |" in done.stdout and "| windows |" in done.stdout
    (result,) = tmp_path.glob("throughput-*.json")
    report = json.loads(result.read_text())
    rows = {r["method"]: r for r in report["rows"]}
    assert list(rows) == ["td3bc", "td3bc:bf16", "td3bc:matmul-medium", "td3bc_torchrl", "plain_td3bc", "cql", "plain_cql", "cql_torchrl", "srtd_pretrain",
                          "softmod_td3bc", "softmod_td3bc_torchrl"]
    assert all(len(r["rounds"]) == 2 and r["updates_per_s"] > 0 for r in rows.values())
    assert rows["td3bc"]["gflop_per_update"] > 0
    pretrain = rows["srtd_pretrain"]
    assert pretrain["gflops"] == pytest.approx(pretrain["gflop_per_update"] * pretrain["updates_per_s"])
    roofs = ["bf16_layer"] * report["cpu"]["bf16_products"] + ["fp32_layer", "fp32_medium_layer"]
    assert [sorted(roof) for roof in report["roof_rounds"]] == [roofs] * 2  # the rows' roofs, once per round
    assert [roof["fp32_layer"] for roof in report["roof_rounds"]] == [max(parts.values()) for parts
                                                                      in report["fp32_roof_parts"]]  # the faster BLAS
    libraries = ["numpy", "onednn", "torch"] if torch.backends.mkldnn.is_available() else ["numpy", "torch"]
    assert all(sorted(parts) == libraries for parts in report["fp32_roof_parts"])
    assert pretrain["fraction_rounds"] == pytest.approx(each_rounds_fraction(pretrain, report, "fp32_layer"))
    assert pretrain["fraction_of_peak"] == statistics.median(pretrain["fraction_rounds"])
    assert rows["cql"]["gflop_per_update"] > rows["td3bc"]["gflop_per_update"]
    assert {r["method"]: r.get("baseline") for r in rows.values()} == {
        "td3bc": "td3bc_torchrl", "td3bc:bf16": "td3bc_torchrl", "td3bc:matmul-medium": "td3bc_torchrl", "td3bc_torchrl": "td3bc_torchrl", "plain_td3bc": "td3bc_torchrl",
        "cql": "cql_torchrl", "plain_cql": "cql_torchrl", "cql_torchrl": "cql_torchrl", "srtd_pretrain": None,
        "softmod_td3bc": "softmod_td3bc_torchrl", "softmod_td3bc_torchrl": "softmod_td3bc_torchrl"}
    assert rows["cql"]["vs_baseline"] == rows["cql"]["updates_per_s"] / rows["cql_torchrl"]["updates_per_s"]
    medium = rows["td3bc:matmul-medium"]
    assert medium["fraction_rounds"] == pytest.approx(each_rounds_fraction(medium, report, "fp32_medium_layer"))
    bf16 = rows["td3bc:bf16"]  # a fraction of a bf16 peak only where bf16 products are the hardware's
    if report["cpu"]["bf16_products"]:
        assert bf16["fraction_rounds"] == pytest.approx(each_rounds_fraction(bf16, report, "bf16_layer"))
    else:
        assert "fraction_of_peak" not in bf16 and bf16["gflops"] > 0
        assert all("bf16_layer" not in roof for roof in report["roof_rounds"])
    round_line = done.stdout.split("round 1/2: ")[1].splitlines()[0]
    assert f"| roof {roofs[0]} " in round_line and all(f"{roof} " in round_line for roof in roofs)
    assert report["matmul_gflops"]["fp32_layer"] > 0 and report["sampler"]["windows_per_s"] > 0
    assert report["matmul_gflops"]["fp32_layer_numpy"] > 0 and report["numpy_blas"].split()[0]  # e.g. scipy-openblas
    np.ones((2, 2), np.float32) @ np.ones((2, 2), np.float32)  # loads numpy's BLAS here, under the same environment
    kernels = [i["architecture"] for i in threadpool_info() if i["user_api"] == "blas" and i.get("architecture")]
    assert not kernels or report["numpy_blas"].endswith(f"({kernels[0]})")  # the kernels the figures ran on
    assert "fp32_layer_numpy" in done.stdout.split("matmul GFLOP/s: ")[1].splitlines()[0]
    assert ("bf16_square_1024" in report["matmul_gflops"]) == report["cpu"]["bf16_products"]
    assert "memory copy GB/s: copy_2.5MB" in done.stdout and report["copy_gbps"]["copy_64MB"] > 0
    assert report["torch_device"] == "cpu" and report["gpu"] is None
    assert report["openmp_wait"] == wait_settings()  # the policy the rows ran under, as this process passed it on
    assert report["command"].startswith("python benchmarks/throughput.py --methods td3bc td3bc:bf16 ")
    assert report["cpu"] == {"model": cpu_model(), "capability": torch.backends.cpu.get_cpu_capability(),
                             "bf16_products": torch.ops.mkldnn._is_mkldnn_bf16_supported()}
    assert done.stdout.startswith(f"CPU: {cpu_model()} ({report['cpu']['capability']}, ")


@pytest.mark.parametrize("script", ["throughput", "profile_step", "env_steps"])
def test_a_benchmark_times_under_the_wait_policy_that_training_runs_with(script):
    # OpenMP reads the policy once, when torch loads: a script that loaded torch first timed spinning waits
    assert policy_at_torch_import(script, path=ROOT / "benchmarks") == "at torch import: PASSIVE"
    assert policy_at_torch_import(script, path=ROOT / "benchmarks", OMP_WAIT_POLICY="ACTIVE") == \
        "at torch import: ACTIVE"


def test_by_default_reduced_precision_rows_are_left_out_where_there_are_no_bfloat16_products(monkeypatch):
    monkeypatch.setattr(throughput, "has_bf16_products", lambda device: True)
    assert throughput.default_rows(torch.device("cpu")) == (throughput.ROWS, [])
    monkeypatch.setattr(throughput, "has_bf16_products", lambda device: False)
    kept, left_out = throughput.default_rows(torch.device("cpu"))
    assert {"td3bc", "cql", "cql:saturated+ftz", "td3bc_torchrl", "srtd_pretrain"} <= set(kept)
    assert {"td3bc:bf16", "td3bc:bf16+compile", "cql:matmul-medium", "srtd_pretrain:matmul-medium"} <= set(left_out)
    assert sorted(kept + left_out) == sorted(throughput.ROWS)
    assert not [name for name in kept if "bf16" in name or "medium" in name]


def test_the_cpu_model_is_read_from_cpuinfo(tmp_path):
    cpuinfo = tmp_path / "cpuinfo"
    cpuinfo.write_text("processor\t: 0\nvendor_id\t: AuthenticAMD\nmodel name\t: AMD EPYC 7B13\n")
    assert cpu_model(cpuinfo) == "AMD EPYC 7B13"
    first = "processor\t: 0\ncpu family\t: 23\nmodel\t\t: 49\nmodel name\t: AMD EPYC\nstepping\t: 0\n"
    cpuinfo.write_text(first + "\nprocessor\t: 1\ncpu family\t: 25\nmodel\t\t: 1\nmodel name\t: AMD EPYC\n")
    assert cpu_model(cpuinfo) == "AMD EPYC (cpu family 23, model 49, stepping 0)"
    assert cpu_model(tmp_path / "absent") != ""


def test_a_device_this_machine_lacks_is_refused_before_any_row_starts(tmp_path):
    done = subprocess.run([sys.executable, str(ROOT / "benchmarks" / "throughput.py"), "--device", "gpu",
                           "--output-dir", str(tmp_path)], capture_output=True, text=True, timeout=120)
    assert done.returncode == 2 and "--device: got 'gpu', expected 'cpu', 'cuda'" in done.stderr
    assert not list(tmp_path.iterdir())


@pytest.mark.skipif(not torch.backends.mkldnn.is_available(), reason="this PyTorch has no oneDNN")
def test_the_onednn_roof_times_the_layer_product():
    a, weight = torch.randn(64, 32), torch.randn(16, 32)
    product = torch.ops.mkldnn._linear_pointwise(a, weight, None, "none", [None], "")  # what the roof times
    torch.testing.assert_close(product, a @ weight.T)
    assert onednn_matmul_gflops(64, 32, 16, seconds=0.01) > 0


def test_flops_of_a_td3bc_update_count_every_product():
    forward, first = linear_flops(10, [3, 4, 1])
    assert (forward, first) == (2 * 10 * 12 + 2 * 10 * 4, 2 * 10 * 12)
    # paper settings: obs 39 + one-hot 10, act 4, 3x256, batch 1280 -> about 4.1 GFLOP per update
    assert 4.0e9 < td3bc_update_flops(batch=1280, observation_dim=49, action_dim=4, hidden=(256,) * 3) < 4.3e9


@pytest.mark.parametrize("skill", [True, False])
def test_flops_of_an_embedding_update_are_the_products_it_runs(skill):
    from torch.utils.flop_counter import FlopCounterMode

    from srtd_torchrl.embedding import EmbeddingLearner

    sizes = dict(n=2, latent_dim=3, skill_hidden=(16, 8, 8), task_hidden=(8, 16))
    learner = EmbeddingLearner(observation_dim=5, action_dim=2, sr_weight=0.01 if skill else 0.0, **sizes)
    rows = 2 * throughput.EPISODE
    data = TensorDict({"observation": torch.randn(rows, 5), "action": torch.rand(rows, 2) * 2 - 1,
                       "quality": torch.rand(rows, 1),
                       "next": {"observation": torch.randn(rows, 5), "reward": torch.randn(rows, 1)}}, [rows])
    batch = throughput.window_buffer(data, batch=24, n=2).sample()
    with FlopCounterMode(display=False) as counter:
        learner.update(batch)
    # the counter's registry has addmm but not the in-place addmm_ of the MMD's three distance blocks per latent
    uncounted = (2 if skill else 1) * 3 * 2 * 24 * 24 * sizes["latent_dim"]
    assert counter.get_total_flops() + uncounted == embedding_update_flops(batch=24, observation_dim=5, action_dim=2,
                                                                           skill=skill, **sizes)
    # the paper's sizes (Table 3) at batch 2048: about 23 GFLOP, four fifths of it the skill decoder's 16k rows
    paper = embedding_update_flops(batch=2048, observation_dim=39, action_dim=4, **throughput.SRTD_EMBEDDING)
    assert 23e9 < paper < 24e9


def test_the_embedding_sizes_counted_are_the_srtd_config_s():
    from hydra import compose, initialize_config_module

    from srtd_torchrl.config import CONFIG_MODULE

    with initialize_config_module(config_module=CONFIG_MODULE, version_base="1.3"):
        method = compose("train", overrides=["method=srtd"]).method
    assert throughput.SRTD_EMBEDDING == {"n": method.stages.embedding.n, "latent_dim": method.stages.embedding.latent_dim,
                                         "skill_hidden": tuple(method.stages.embedding.skill_hidden),
                                         "task_hidden": tuple(method.stages.embedding.task_hidden)}


def test_flops_of_a_cql_update_grow_with_the_sampled_actions():
    # paper settings: 1 + 3 x 10 actions per state through both critics -> about 71 GFLOP per update
    paper = dict(batch=1280, observation_dim=49, action_dim=4, hidden=(256,) * 3)
    assert 70e9 < cql_update_flops(**paper) < 72e9
    critic, first = linear_flops(1280, [53, 256, 256, 256, 1])
    # 10 more actions of each kind: 30 more rows per state, forward and backward, in both critics
    extra = cql_update_flops(**paper, num_random=20) - cql_update_flops(**paper)
    assert extra == 2 * 30 * (3 * critic - first)


@pytest.mark.skipif(not torch.cuda.is_available(), reason="needs a CUDA device")
def test_the_benchmark_times_the_rows_on_a_gpu(tmp_path):
    done = subprocess.run(
        [sys.executable, str(ROOT / "benchmarks" / "throughput.py"), "--device", "cuda", "--methods", "td3bc",
         "td3bc:bf16", "td3bc_torchrl", "plain_td3bc", "cql", "srtd_pretrain", "--rounds", "1", "--seconds", "0.1",
         "--warmup", "1", "--batch", "32", "--output-dir", str(tmp_path)],
        capture_output=True, text=True, timeout=600,
    )
    assert done.returncode == 0, done.stderr[-2000:]
    report = json.loads(next(tmp_path.glob("throughput-*.json")).read_text())
    assert report["torch_device"] == "cuda" and report["gpu"]
    assert all(r["updates_per_s"] > 0 for r in report["rows"])
