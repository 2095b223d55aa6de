"""SIGKILL each long command at seeded random moments, rerun it, compare with an uninterrupted run.

The moments count from the command's first checkpoint of that start (``state.json`` of a
collection, ``checkpoint.pt`` of a training run, the export's temporary file), so every kill
lands in the work and each rerun resumes from what the killed one saved; the default export test
has the export kill itself in the middle of its write. The default part kills each command once (a
collection right after the middle one of its uninterrupted run's checkpoints, which lands at one
point of the work whatever the machine's speed or load); ``pytest -m slow`` runs the kill loops
(five seeded random moments per command, each 2-15% of that work, so that they fit any machine's
speed) and the kills during SRTD+ID's embedding and agent stages.
"""

import json
import random
import signal
import subprocess

import pytest

from tests.reliability.conftest import (
    checksums,
    command,
    kill_after,
    leftovers,
    run_ok,
    seconds_of_work,
    writes_of_work,
)


def _sac(total_steps):
    return ["behavior=sac", "tasks=[reach-v3]", f"scale.sac.total_steps={total_steps}", "scale.sac.checkpoint_every=100"]


SCRIPTED = ["behavior=scripted", "tasks=[reach-v3,drawer-close-v3]"]
SAC = _sac(400)
# the kill loops' runs, with work enough for five kills: every noise level of scale=small, none skipped
# (six checkpoints per task), and 700 SAC steps
SCRIPTED_ALL_LEVELS = [*SCRIPTED, "scale.scripted.noise_levels=[null,2.0,1.0,0.6,0.3,0.1]",
                       "scale.scripted.expert_success=1.1"]
SAC_LONGER = _sac(700)


def _collect(root, *extra):
    return command("data_collection.collect", f"data_root={root / 'data'}", f"hydra.run.dir={root / 'run'}", *extra)


def _kill_loop(cmd, moments, progress):
    killed = 0
    for moment in moments:
        killed += kill_after(cmd, moment, after_writing=progress)
    run_ok(cmd)
    return killed


def _collection_progress(root):
    return root / "data" / ".collect", "**/state.json"


@pytest.mark.parametrize("behavior", [SCRIPTED, SAC], ids=["scripted", "sac"])
def test_collect_killed_once_gives_the_uninterrupted_datasets(tmp_path, behavior):
    writes = writes_of_work(_collect(tmp_path / "ref", *behavior), after_writing=_collection_progress(tmp_path / "ref"))
    assert writes >= 3, "the reference collection must checkpoint in its work's middle"
    cmd, progress = _collect(tmp_path / "run", *behavior), _collection_progress(tmp_path / "run")
    assert kill_after(cmd, 0.0, after_writing=progress, writes=writes // 2)  # a checkpoint in the work's middle
    run_ok(cmd)
    assert checksums(tmp_path / "run" / "data") == checksums(tmp_path / "ref" / "data")
    assert not leftovers(tmp_path / "run" / "data")


def _moments(rng, work):
    """Five kill moments, each 2-15% of ``work`` seconds into a start's work: together they leave its end to the rerun."""
    return [rng.uniform(0.02, 0.15) * work for _ in range(5)]


@pytest.mark.slow
@pytest.mark.parametrize("behavior", [SCRIPTED_ALL_LEVELS, SAC_LONGER], ids=["scripted", "sac"])
def test_collect_kill_loop(tmp_path, behavior):
    rng = random.Random(0)
    moments = _moments(rng, seconds_of_work(_collect(tmp_path / "ref", *behavior),
                                            after_writing=_collection_progress(tmp_path / "ref")))
    assert _kill_loop(_collect(tmp_path / "run", *behavior), moments, _collection_progress(tmp_path / "run")) >= 3
    assert checksums(tmp_path / "run" / "data") == checksums(tmp_path / "ref" / "data")
    assert not leftovers(tmp_path / "run" / "data")


@pytest.fixture(scope="module")
def store(tmp_path_factory):
    from tests.train_fixtures import synthetic_mt10_store

    return synthetic_mt10_store(tmp_path_factory.mktemp("store"))


def _train(store, run_dir, method="td3bc", updates=300):
    return command("srtd_torchrl.train", f"data_root={store.root}", "scale=smoke", f"method={method}",
                   f"scale.train.updates.default={updates}", "scale.train.checkpoint_every=20",
                   "scale.train.log_every=1", "scale.train.eval_every=0", "scale.train.eval_episodes=1",
                   "env.max_episode_steps=10", "method.agent.hidden=[32,32]", f"hydra.run.dir={run_dir}",
                   *(["method.stages.embedding.skill_hidden=[32]", "method.stages.embedding.task_hidden=[32]",
                      "scale.embedding.epochs=20"] if method != "td3bc" else []))


def _check_train(reference, run):
    ref = json.loads((reference / "results.json").read_text())
    got = json.loads((run / "results.json").read_text())
    assert got["updates"] == ref["updates"]
    steps = [int(r.split(",")[0]) for r in (run / "logs/scalars/loss_qvalue.csv").read_text().splitlines()]
    assert steps == list(range(1, ref["updates"] + 1))
    assert got["last_losses"] == pytest.approx(ref["last_losses"], rel=1e-3)
    assert not leftovers(run)


@pytest.fixture(scope="module")
def references(store, tmp_path_factory):
    """``method -> folder`` of its uninterrupted run, made on first use and shared by the kill tests."""
    root = tmp_path_factory.mktemp("references")

    def reference(method):
        if not (root / method).exists():
            run_ok(_train(store, root / method, method))
        return root / method

    return reference


@pytest.mark.parametrize("method, moment, progress", [
    ("td3bc", 0.3, "checkpoint.pt"),
    pytest.param("srtd_id", 0.3, "embedding/checkpoint.pt", marks=pytest.mark.slow),  # during the embedding stage
    pytest.param("srtd_id", 0.3, "checkpoint.pt", marks=pytest.mark.slow),  # during the agent stage
], ids=["td3bc", "srtd_id-embedding-stage", "srtd_id-agent-stage"])
def test_train_killed_once_resumes_to_the_same_end(store, references, tmp_path, method, moment, progress):
    cmd = _train(store, tmp_path / "run", method)
    assert kill_after(cmd, moment, after_writing=(tmp_path / "run", progress))
    run_ok(cmd)
    _check_train(references(method), tmp_path / "run")


@pytest.mark.slow
@pytest.mark.parametrize("method", ["td3bc", "srtd_id"])
def test_train_kill_loop(store, tmp_path, method):
    rng = random.Random(1)
    work = seconds_of_work(_train(store, tmp_path / "ref", method, updates=1500),
                           after_writing=(tmp_path / "ref", "checkpoint.pt"))
    cmd = _train(store, tmp_path / "run", method, updates=1500)
    assert _kill_loop(cmd, _moments(rng, work), (tmp_path / "run", "checkpoint.pt")) >= 3
    _check_train(tmp_path / "ref", tmp_path / "run")


def _export(store, path):
    return [command("x")[0], "-c", "from srtd_torchrl.data.exchange.cli import export_main; export_main()",
            "hdf5", str(store.root), str(path), "--mix", "mr5_rp3_me2"]


def _check_export(reference, path):
    import h5py
    import numpy as np

    with h5py.File(reference, "r") as ref, h5py.File(path, "r") as got:
        for name in ("observations", "actions", "rewards", "terminals", "timeouts", "infos/task_id"):
            np.testing.assert_array_equal(ref[name][:], got[name][:])


# The export SIGKILLs itself as it starts its third HDF5 dataset: killed in the state the test is about (a
# temporary file half written), whatever the machine's speed. A kill timed from outside could miss an export
# that writes and renames its file between two looks at the folder.
KILLED_MID_WRITE = """
import os, signal, h5py
write = h5py.Group.create_dataset
def dies_at_the_third(self, *args, _done=[0], **kwargs):
    if _done[0] == 2:
        os.kill(os.getpid(), signal.SIGKILL)
    _done[0] += 1
    return write(self, *args, **kwargs)
h5py.Group.create_dataset = dies_at_the_third
from srtd_torchrl.data.exchange.cli import export_main; export_main()
"""


def test_export_killed_mid_write_leaves_no_partial_file(store, tmp_path):
    run_ok(_export(store, tmp_path / "ref.hdf5"))
    cmd = _export(store, tmp_path / "mix.hdf5")
    killed = subprocess.run([cmd[0], "-c", KILLED_MID_WRITE, *cmd[3:]], capture_output=True, timeout=300)
    assert killed.returncode == -signal.SIGKILL, killed.stderr[-2000:]
    assert not (tmp_path / "mix.hdf5").exists() and leftovers(tmp_path)  # only the temporary was written
    run_ok(cmd)
    _check_export(tmp_path / "ref.hdf5", tmp_path / "mix.hdf5")
    assert not leftovers(tmp_path)  # the rerun removed what the killed writer left


@pytest.mark.slow
def test_export_kill_loop_leaves_no_partial_file(store, tmp_path):
    import h5py

    run_ok(_export(store, tmp_path / "ref.hdf5"))
    cmd = _export(store, tmp_path / "mix.hdf5")
    killed = 0
    for moment in (0.0, 0.01, 0.02, 0.05, 0.1):  # counted from the temporary file's first write
        killed += kill_after(cmd, moment, after_writing=(tmp_path, ".mix.hdf5.tmp-*"))
        assert not (tmp_path / "mix.hdf5").exists() or h5py.is_hdf5(tmp_path / "mix.hdf5")
    assert killed
    run_ok(cmd)
    _check_export(tmp_path / "ref.hdf5", tmp_path / "mix.hdf5")
    assert not leftovers(tmp_path)  # the rerun removed what the killed writers left


KILLED_BEFORE_THE_MOVE = """
import os, signal, sys, minari
create = minari.create_dataset_from_buffers
def created_then_killed(*args, **kwargs):
    create(*args, **kwargs)
    os.kill(os.getpid(), signal.SIGKILL)  # the dataset made, not yet moved into place
minari.create_dataset_from_buffers = created_then_killed
from srtd_torchrl.data.exchange.cli import export_main; export_main()
"""


def test_minari_export_killed_leaves_no_dataset_and_the_rerun_makes_it(store, tmp_path):
    pytest.importorskip("minari")
    import sys

    root = tmp_path / "minari"
    argv = ["minari", str(store.root), "srtd/mt10-kill-v0", "--mix", "mr5_rp3_me2", "--root", str(root)]
    killed = subprocess.run([sys.executable, "-c", KILLED_BEFORE_THE_MOVE, *argv], capture_output=True, timeout=300)
    assert killed.returncode == -signal.SIGKILL, killed.stderr[-2000:]
    assert not (root / "srtd" / "mt10-kill-v0").exists() and list(root.glob(".srtd-export.tmp-*"))
    run_ok([sys.executable, "-c", "from srtd_torchrl.data.exchange.cli import export_main; export_main()", *argv])
    assert (root / "srtd" / "mt10-kill-v0" / "data" / "metadata.json").exists()
    assert not list(root.glob(".srtd-export.tmp-*"))  # the killed writer's staging folder is gone
