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


def test_clean_removes_temporaries(store, written, capsys):
    (written.path.parent / ".ME.tmp-1").mkdir()
    assert main(["clean", str(store.root)]) == 0
    assert "removed 1" in capsys.readouterr().out
    assert store.unfinished() == []


def test_console_script_is_installed(tmp_path):
    result = subprocess.run(
        [sys.executable, "-m", "srtd_torchrl.data.cli", "list", str(tmp_path)], capture_output=True, text=True
    )
    assert result.returncode == 0 and "no datasets" in result.stdout
