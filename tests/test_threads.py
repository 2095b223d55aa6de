"""Each command's CPU threads and OpenMP wait policy: set before torch loads, a share of the cores, checked."""

import copy
import importlib.metadata
import os

import pytest
import torch
from hydra import compose, initialize_config_module
from hydra.core.hydra_config import HydraConfig
from hydra.types import RunMode
from omegaconf import open_dict

from srtd_torchrl import threads
from srtd_torchrl.config import CONFIG_MODULE
from srtd_torchrl.errors import SrtdError
from srtd_torchrl.threads import (
    LateWaitPolicyWarning,
    idle_threads_spin,
    jobs_at_once,
    resolve_threads,
    set_threads,
    torch_threads,
    usable_cores,
    wait_passively,
)
from tests.torch_import_spy import policy_at_torch_import, run_without_a_policy


@pytest.fixture
def restore_threads():
    before = torch.get_num_threads()
    yield
    torch.set_num_threads(before)


@pytest.fixture
def no_thread_variables(monkeypatch):
    for name in ("OMP_NUM_THREADS", "SLURM_CPUS_PER_TASK"):
        monkeypatch.delenv(name, raising=False)


def entry_point_modules() -> list[str]:
    scripts = importlib.metadata.distribution("srtd-torchrl").entry_points.select(group="console_scripts")
    return sorted({script.module for script in scripts})


def test_every_command_waits_passively_from_before_torch_loads():
    # each console script's module is in one of the two packages whose __init__ sets the policy first
    modules = entry_point_modules()
    assert "srtd_torchrl.train" in modules and "data_collection.collect" in modules
    assert all(m.split(".")[0] in ("srtd_torchrl", "data_collection") for m in modules), modules
    assert policy_at_torch_import("srtd_torchrl.train") == "at torch import: PASSIVE"
    assert policy_at_torch_import("data_collection.collect") == "at torch import: PASSIVE"


def test_a_policy_the_user_chose_is_kept():
    assert policy_at_torch_import("srtd_torchrl.train", OMP_WAIT_POLICY="ACTIVE") == "at torch import: ACTIVE"
    assert policy_at_torch_import("srtd_torchrl.train", GOMP_SPINCOUNT="10000") == "at torch import: None"


def late_import_warnings(code: str, **env: str) -> list[str]:
    """The LateWaitPolicyWarning lines a fresh interpreter prints running ``code`` (no policy variable set but
    ``env``'s)."""
    return [line for line in run_without_a_policy(code, **env).stderr.splitlines() if "LateWaitPolicyWarning" in line]


def test_importing_the_package_after_torch_says_that_this_process_keeps_spinning():
    (warning,) = late_import_warnings("import torch, srtd_torchrl")
    assert "Import srtd_torchrl before torch, or set OMP_WAIT_POLICY" in warning
    assert late_import_warnings("import srtd_torchrl, torch") == []
    assert late_import_warnings("import torch, srtd_torchrl", OMP_WAIT_POLICY="ACTIVE") == []  # the user's choice


def test_wait_passively_sets_only_an_unset_policy(monkeypatch):
    monkeypatch.setattr(threads, "_late_policy", threads._late_policy)  # put back after the late call below
    monkeypatch.delenv("OMP_WAIT_POLICY", raising=False)
    monkeypatch.setenv("GOMP_SPINCOUNT", "5")
    wait_passively()
    assert "OMP_WAIT_POLICY" not in os.environ
    monkeypatch.delenv("GOMP_SPINCOUNT")
    with pytest.warns(LateWaitPolicyWarning):  # this test process loaded torch first: only its children get it
        wait_passively()
    assert os.environ["OMP_WAIT_POLICY"] == "PASSIVE"
    assert idle_threads_spin()  # the environment says passive, but this process's OpenMP read no policy


@pytest.mark.parametrize("variables, spins", [
    ({"OMP_WAIT_POLICY": "PASSIVE"}, False), ({"OMP_WAIT_POLICY": "passive"}, False),
    ({"OMP_WAIT_POLICY": "ACTIVE"}, True), ({}, True), ({"GOMP_SPINCOUNT": "1000"}, False),
    ({"GOMP_SPINCOUNT": "10k"}, False), ({"GOMP_SPINCOUNT": "300000"}, True), ({"GOMP_SPINCOUNT": "1M"}, True),
    ({"GOMP_SPINCOUNT": "infinite"}, True), ({"GOMP_SPINCOUNT": "lots"}, True),
    ({"OMP_WAIT_POLICY": "PASSIVE", "GOMP_SPINCOUNT": "300000"}, True),
])
def test_idle_threads_spin_as_libgomp_reads_the_policy(monkeypatch, variables, spins):
    monkeypatch.setattr(threads, "_late_policy", False)
    for name in ("OMP_WAIT_POLICY", "GOMP_SPINCOUNT"):
        monkeypatch.delenv(name, raising=False)
    for name, value in variables.items():
        monkeypatch.setenv(name, value)
    assert idle_threads_spin() == spins


def test_usable_cores_are_the_affinity_capped_by_slurm(monkeypatch, no_thread_variables):
    monkeypatch.setattr(os, "sched_getaffinity", lambda pid: {0, 1, 2, 3, 4, 5})
    assert usable_cores() == 6
    monkeypatch.setenv("SLURM_CPUS_PER_TASK", "4")
    assert usable_cores() == 4 == resolve_threads("auto")
    monkeypatch.setenv("SLURM_CPUS_PER_TASK", "16")  # a larger allocation than this process may use
    assert usable_cores() == 6


def test_auto_takes_omp_num_threads_where_set(monkeypatch, no_thread_variables):
    monkeypatch.setattr(os, "sched_getaffinity", lambda pid: {0, 1, 2, 3})
    assert resolve_threads("auto") == resolve_threads(None) == 4
    monkeypatch.setenv("OMP_NUM_THREADS", "3")
    assert resolve_threads("auto") == 3
    assert resolve_threads(2) == 2  # a count given is the count used


@pytest.mark.parametrize("n_jobs, expected", [(2, 2), (3, 3), (-1, 4), (-2, 3), (8, 8)])
def test_a_joblib_multirun_divides_the_cores_among_its_jobs(monkeypatch, no_thread_variables, n_jobs, expected):
    monkeypatch.setattr(os, "sched_getaffinity", lambda pid: {0, 1, 2, 3})
    with initialize_config_module(config_module=CONFIG_MODULE, version_base="1.3"):
        cfg = compose("train", overrides=["hydra/launcher=local_parallel", f"hydra.launcher.n_jobs={n_jobs}"],
                      return_hydra_config=True)

    def in_mode(mode: RunMode) -> None:  # Hydra's config as a job of that mode sees it (set_config locks it)
        job = copy.deepcopy(cfg)
        with open_dict(job):
            job.hydra.mode = mode
        HydraConfig.instance().set_config(job)

    try:
        in_mode(RunMode.MULTIRUN)
        assert jobs_at_once() == expected
        assert resolve_threads("auto") == max(4 // expected, 1)
        in_mode(RunMode.RUN)  # a single run with the same launcher named runs alone
        assert jobs_at_once() == 1
    finally:
        HydraConfig.instance().cfg = None
    assert jobs_at_once() == 1  # outside Hydra


@pytest.mark.parametrize("bad", [0, -2, 1.5, "many", True])
def test_a_bad_thread_count_names_file_and_key(bad):
    with pytest.raises(SrtdError, match=rf"^conf/collect.yaml: threads: got {bad!r}, expected 'auto' or an integer >= 1$"):
        resolve_threads(bad, where="conf/collect.yaml")


def test_set_threads_sets_pytorch_s_pool(restore_threads):
    assert set_threads(1) == 1 == torch.get_num_threads()


def test_torch_threads_sets_the_count_inside_and_restores_it_after_an_error(restore_threads):
    torch.set_num_threads(2)
    with pytest.raises(RuntimeError, match="inside"), torch_threads(1):
        assert torch.get_num_threads() == 1
        raise RuntimeError("inside")
    assert torch.get_num_threads() == 2


def plain_cli_calls(root: str) -> dict:
    from srtd_torchrl.data.cli import main as data_main
    from srtd_torchrl.data.exchange.cli import export_main, import_main
    from srtd_torchrl.evaluation.embedding_map import main as embed_map_main

    return {"srtd-data": lambda t: data_main(["--threads", t, "list", root]),
            "srtd-export": lambda t: export_main(["hdf5", root, "out.h5", "--mix", "me10", "--threads", t]),
            "srtd-import": lambda t: import_main(["hdf5", "in.h5", root, "--task", "reach-v3", "--quality", "MR",
                                                  "--threads", t]),
            "srtd-embed-map": lambda t: embed_map_main([root, "--threads", t])}


@pytest.mark.parametrize("prog", ["srtd-data", "srtd-export", "srtd-import", "srtd-embed-map"])
def test_plain_clis_refuse_a_bad_threads_option(prog, tmp_path, capsys):
    with pytest.raises(SystemExit) as exited:
        plain_cli_calls(str(tmp_path))[prog]("0")
    assert exited.value.code == 2
    assert "--threads: got '0', expected 'auto' or an integer >= 1" in capsys.readouterr().err


def test_srtd_data_sets_its_threads(tmp_path, restore_threads):
    from srtd_torchrl.data.cli import main

    assert main(["--threads", "1", "list", str(tmp_path)]) == 0
    assert torch.get_num_threads() == 1
