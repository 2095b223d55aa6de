"""pyproject.toml ships every folder of conf/ and every package (a non-editable install has all configs), and the PEP 561 marker."""

from pathlib import Path

import tomllib

ROOT = Path(__file__).resolve().parents[1]


def test_every_conf_folder_is_a_listed_package():
    listed = set(tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["setuptools"]["packages"])
    folders = {
        "srtd_torchrl.conf" + "".join("." + part for part in p.relative_to(ROOT / "conf").parts)
        for p in [ROOT / "conf", *(ROOT / "conf").rglob("*")]
        if p.is_dir() and p.name != "__pycache__"
    }
    assert folders <= listed, sorted(folders - listed)


def test_every_python_package_is_listed():
    listed = set(tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["setuptools"]["packages"])
    packages = {
        ".".join(p.parent.relative_to(ROOT).parts)
        for top in ("srtd_torchrl", "data_collection")
        for p in (ROOT / top).rglob("__init__.py")
    }
    assert packages <= listed, sorted(packages - listed)


def test_the_package_is_marked_typed_and_ships_the_marker():
    assert (ROOT / "srtd_torchrl" / "py.typed").is_file()
    package_data = tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["setuptools"]["package-data"]
    assert "py.typed" in package_data["srtd_torchrl"]
