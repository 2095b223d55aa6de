import subprocess
import sys

import pytest

from srtd_torchrl.data.cli import main
from tests.conftest import write_synthetic


def test_list_prints_the_table(store, written, capsys):
    assert main(["list", str(store.root)]) == 0
    out = capsys.readouterr().out
    assert "reach-v3" in out and "MR" in out and "synthetic" in out


def test_check_fails_on_a_corrupted_dataset(store, written, capsys):
    write_synthetic(store, "push-v3", "RP")
    assert main(["check", str(store.root)]) == 0
    (written.path / "data" / "action.memmap").write_bytes(b"")
    assert main(["check", str(store.root)]) == 1
    assert "action.memmap" in capsys.readouterr().out


def test_mix_shows_assignment_and_presence(store, written, capsys):
    assert main(["mix", str(store.root), "mr10"]) == 0
    lines = capsys.readouterr().out.splitlines()
    assert "present" in lines[1] and "reach-v3" in lines[1]
    assert all("MISSING" in line for line in lines[2:])


def test_bad_mix_exits_2_with_one_line(store, capsys):
    with pytest.raises(SystemExit) as exited:
        main(["mix", str(store.root), "MR 3, ME 3"])
    assert exited.value.code == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "adds up to 6, expected 10" in err[0]


def gone_pid() -> int:
    """The id of a process that has exited."""
    return int(subprocess.run([sys.executable, "-c", "import os; print(os.getpid())"], capture_output=True,
                              text=True).stdout)


def test_clean_removes_temporaries(store, written, capsys):
    (written.path.parent / f".ME.tmp-{gone_pid()}-0a1b2c3d").mkdir()  # a killed writer's
    (written.path.parent / ".RP.tmp-0a1b2c3d").mkdir()  # named before temporaries carried their writer's pid
    assert main(["clean", str(store.root)]) == 0
    assert "removed 2" in capsys.readouterr().out
    assert store.unfinished() == []


def test_clean_leaves_a_dataset_that_a_running_process_writes(store, written, capsys):
    running = subprocess.Popen([sys.executable, "-c", "import time; time.sleep(60)"])
    try:
        live = written.path.parent / f".ME.tmp-{running.pid}-0a1b2c3d"
        (live / "data").mkdir(parents=True)
        assert main(["list", str(store.root)]) == 0
        assert f"being written by running process {running.pid} (left alone): {live}" in capsys.readouterr().out
        assert main(["clean", str(store.root)]) == 0
        out = capsys.readouterr().out
        assert "removed 0" in out and f"being written by running process {running.pid}" in out
        assert (live / "data").is_dir()
    finally:
        running.kill()
        running.wait()
    assert main(["clean", str(store.root)]) == 0  # its writer gone, it is a leftover like any other
    assert "removed 1" in capsys.readouterr().out and not live.exists()


def test_console_script_is_installed(tmp_path):
    result = subprocess.run(
        [sys.executable, "-m", "srtd_torchrl.data.cli", "list", str(tmp_path)], capture_output=True, text=True
    )
    assert result.returncode == 0 and "no datasets" in result.stdout


def test_clean_removes_what_gone_writers_left_anywhere_under_the_folder(tmp_path, capsys):
    gone = gone_pid()
    running = subprocess.Popen([sys.executable, "-c", "import time; time.sleep(60)"])
    try:
        run = tmp_path / "outputs" / "run"
        run.mkdir(parents=True)
        leftovers = [run / f".results.json.tmp-{gone}", tmp_path / f".mix.hdf5.tmp-{gone}"]
        for path in leftovers:
            path.write_text("partial")
        (tmp_path / f".srtd-export.tmp-{gone}" / "srtd").mkdir(parents=True)
        live = run / f".checkpoint.pt.tmp-{running.pid}"
        live.write_text("being written")
        assert main(["clean", str(tmp_path)]) == 0
        assert "removed 3 temporary file(s) and folder(s)" in capsys.readouterr().out  # the live one stays
        assert live.exists() and not any(p.exists() for p in leftovers)
        assert not (tmp_path / f".srtd-export.tmp-{gone}").exists()
    finally:
        running.kill()
        running.wait()


def test_a_folder_above_stores_lists_each_store_and_calls_nothing_corrupt(tmp_path, capsys):
    from srtd_torchrl.data import DatasetStore

    write_synthetic(DatasetStore(tmp_path / "data" / "quickstart"), "reach-v3", "MR")
    write_synthetic(DatasetStore(tmp_path / "data" / "big"), "push-v3", "ME")
    (tmp_path / "data" / "outputs" / "x" / "y").mkdir(parents=True)  # not a store: no suite folder
    assert main(["check", str(tmp_path / "data")]) == 0
    out = capsys.readouterr().out
    assert out.startswith(f"no store at {tmp_path / 'data'} itself; the store(s) below it:\n")
    assert f"\n{tmp_path / 'data' / 'big'}:\n" in out and f"\n{tmp_path / 'data' / 'quickstart'}:\n" in out
    assert "reach-v3" in out and "push-v3" in out and "missing" not in out
    assert main(["list", str(tmp_path / "data" / "outputs")]) == 0
    assert capsys.readouterr().out.startswith("no datasets under")
