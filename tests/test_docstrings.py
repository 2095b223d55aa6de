"""The examples in the package's docstrings run, print what they say, and clean up after themselves."""

import doctest
import importlib
import pkgutil
import tempfile

import pytest

import data_collection
import srtd_torchrl


def _modules():
    for package in (srtd_torchrl, data_collection):
        for info in pkgutil.walk_packages(package.__path__, package.__name__ + "."):
            if ".conf" not in info.name:
                yield info.name


@pytest.mark.parametrize("name", sorted(_modules()))
def test_docstring_examples(name, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    scratch = tmp_path / "tmpdir"
    scratch.mkdir()
    monkeypatch.setattr(tempfile, "tempdir", str(scratch))
    module = importlib.import_module(name)
    result = doctest.testmod(module, optionflags=doctest.ELLIPSIS | doctest.NORMALIZE_WHITESPACE)
    assert result.failed == 0
    assert not list(scratch.iterdir()), f"{name}'s examples left files in the temporary folder"
