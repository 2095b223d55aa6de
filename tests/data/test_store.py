import pytest

from srtd_torchrl.data import DatasetStore, format_listing
from srtd_torchrl.errors import DatasetError
from tests.conftest import write_synthetic


def test_layout_is_suite_task_quality(store, written):
    assert written.path == store.root / "mt10" / "reach-v3" / "MR"
    assert store.exists("mt10", "reach-v3", "MR") and not store.exists("mt10", "reach-v3", "ME")


def test_listing_shows_counts_source_and_policy_quality(store, written):
    write_synthetic(store, "push-v3", "ME", episodes=2)
    (store.root / "mt10" / "push-v3" / "RP").mkdir()  # a folder without dataset.json
    entries = store.entries()
    assert [(e.task, e.quality) for e in entries] == [("push-v3", "ME"), ("push-v3", "RP"), ("reach-v3", "MR")]
    table = format_listing(entries)
    assert "reach-v3" in table and "21" in table and "synthetic" in table and "0.00-0.50" in table
    assert "missing" in table.splitlines()[2]


def test_verify_reports_corruption_without_touching_other_datasets(store, written):
    other = write_synthetic(store, "push-v3", "ME")
    (written.path / "data" / "episode.memmap").write_bytes(b"\0" * 3)
    entries = {e.task: e for e in store.entries(verify=True)}
    assert "episode.memmap" in entries["reach-v3"].problem
    assert entries["push-v3"].problem is None
    assert store.load("mt10", "push-v3", "ME").metadata.checksum == other.metadata.checksum


def test_load_checks_the_folder_names_the_dataset(store, written):
    wrong = store.root / "mt10" / "push-v3" / "MR"
    wrong.parent.mkdir(parents=True)
    written.path.rename(wrong)
    with pytest.raises(DatasetError, match="task: says 'reach-v3', its folder says 'push-v3'"):
        store.load("mt10", "push-v3", "MR")


def test_unknown_quality_and_file_root_are_refused(tmp_path, store):
    with pytest.raises(DatasetError, match="quality: got 'XX'"):
        store.path("mt10", "reach-v3", "XX")
    (tmp_path / "file").write_text("")
    with pytest.raises(DatasetError, match="data_root: is a file"):
        DatasetStore(tmp_path / "file")


def test_unfinished_writes_are_listed_separately(store, written):
    (written.path.parent / ".ME.tmp-0000").mkdir()
    assert [p.name for p in store.unfinished()] == [".ME.tmp-0000"]
    assert [e.quality for e in store.entries()] == ["MR"]


def test_a_temporary_file_of_a_running_writer_is_left_alone(tmp_path):
    import os
    import subprocess
    import sys

    from srtd_torchrl.atomic import temporary_sibling

    target = tmp_path / "results.json"
    gone = subprocess.run([sys.executable, "-c", "import os; print(os.getpid())"], capture_output=True, text=True)
    running = subprocess.Popen([sys.executable, "-c", "import time; time.sleep(60)"])
    try:
        stale = tmp_path / f".results.json.tmp-{int(gone.stdout)}"
        alive = tmp_path / f".results.json.tmp-{running.pid}"
        mine = tmp_path / f".results.json.tmp-{os.getpid()}"
        for path in (stale, alive, mine):
            path.write_text("partial")
        assert temporary_sibling(target) == mine
        assert alive.exists() and not stale.exists() and not mine.exists()
    finally:
        running.kill()
        running.wait()
    temporary_sibling(target)
    assert not alive.exists()  # once its writer is gone


def test_the_listing_says_where_a_criterion_was_not_met_and_a_stand_in_was_used(tmp_path):
    import dataclasses

    from srtd_torchrl.data import DatasetStore
    from srtd_torchrl.data.store import format_listing
    from tests.conftest import metadata_for, synthetic_episode

    store = DatasetStore(tmp_path)
    met = {"medium": {"met": True}, "expert": {"met": True}}
    for task, extra in (("reach-v3", met), ("door-open-v3", met | {"expert": {"met": False}}), ("push-v3", {})):
        store.write([synthetic_episode(5, seed=0)], dataclasses.replace(metadata_for(task, "ME"), extra=extra))
    rows = {line.split()[1]: line.split() for line in format_listing(store.entries()).splitlines()[1:]}
    assert format_listing(store.entries()).splitlines()[0].split()[-2:] == ["criteria", "status"]
    assert rows["reach-v3"][-2] == "met" and rows["push-v3"][-2] == "-"
    assert rows["door-open-v3"][-3:-1] == ["expert", "stand-in"]
