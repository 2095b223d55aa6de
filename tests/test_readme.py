"""The README's Python example runs as written (on a small synthetic store, with fewer updates)."""

import re
from pathlib import Path

from tests.train_fixtures import synthetic_mt10_store

README = Path(__file__).resolve().parents[1] / "README.md"


def python_blocks():
    return re.findall(r"```python\n(.*?)```", README.read_text(), flags=re.S)


def test_the_custom_loss_example_trains_and_evaluates(tmp_path, monkeypatch, capsys):
    (example,) = [b for b in python_blocks() if "class BCWeightedTD3" in b]
    monkeypatch.chdir(tmp_path)
    synthetic_mt10_store(tmp_path / "data", mix="me10")
    example = example.replace("UPDATES = 1_000", "UPDATES = 4")
    example = example.replace("batch_size=256", "batch_size=32").replace("episodes_per_task=2", "episodes_per_task=1")
    exec(compile(example, str(README), "exec"), {"__name__": "readme"})
    assert "mean" in capsys.readouterr().out
    assert (tmp_path / "runs" / "custom" / "checkpoint.pt").exists()
