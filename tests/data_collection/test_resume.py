"""A SAC collector killed with SIGKILL mid-training resumes from its checkpoint."""

import json
import os
import signal
import subprocess
import sys
import time

from data_collection.stream import EpisodeStream
from srtd_torchrl.data import QUALITIES, DatasetStore

TOTAL = 1000


def _command(root):
    return [sys.executable, "-m", "data_collection.collect", "behavior=sac", "tasks=[reach-v3]",
            f"scale.sac.total_steps={TOTAL}", "scale.sac.checkpoint_every=100", "scale.sac.snapshot_every=500",
            f"data_root={root / 'data'}", f"hydra.run.dir={root / 'run'}"]


def test_sigkill_then_rerun_loses_and_duplicates_nothing(tmp_path):
    work = tmp_path / "data/.collect/mt10/reach-v3/sac-seed0"
    process = subprocess.Popen(_command(tmp_path), stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    deadline = time.time() + 120
    killed_at = None
    while time.time() < deadline and process.poll() is None:
        state_file = work / "state.json"
        if state_file.exists():
            state = json.loads(state_file.read_text())
            if state["num_timesteps"] >= 300:
                os.kill(process.pid, signal.SIGKILL)
                killed_at = state["num_timesteps"]
                break
        time.sleep(0.05)
    process.wait()
    assert killed_at is not None, "the collector finished or stalled before it could be killed"

    rerun = subprocess.run(_command(tmp_path), capture_output=True, text=True, timeout=300)
    assert rerun.returncode == 0, rerun.stderr[-2000:]
    log = (tmp_path / "run" / "collect.log").read_text()
    resumed = [line for line in log.splitlines() if "resuming sac from step" in line]
    assert resumed and int(resumed[0].split("step ")[1].split()[0]) >= killed_at  # the checkpoint was reused

    state = json.loads((work / "state.json").read_text())
    assert state["finished"] and state["num_timesteps"] == TOTAL
    stream = EpisodeStream(work / "stream").episodes()
    assert len(stream) == state["episodes"] == TOTAL // 50
    assert sum(e.batch_size[0] for e in stream) == TOTAL
    store = DatasetStore(tmp_path / "data")
    for quality in QUALITIES:
        store.load("mt10", "reach-v3", quality)
    assert not list((work / "stream").glob(".*tmp*")) and not list(store.root.glob("mt10/*/.*tmp*"))
