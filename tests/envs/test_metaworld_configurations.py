import json
import os
import re
import stat
import time
from types import SimpleNamespace

import metaworld
import pytest

from srtd_torchrl.envs import metaworld_configurations as module
from srtd_torchrl.envs.metaworld_configurations import (
    CACHE_VARIABLE,
    ConfigurationCacheWarning,
    cache_folder,
    task_configurations,
)


@pytest.fixture(scope="module")
def drawn():
    return tuple(metaworld.MT1("reach-v3", seed=0).train_tasks)


@pytest.fixture
def draws(monkeypatch, tmp_path, drawn):
    """Keep configurations under ``tmp_path``; count Meta-World's draws (answered with the real draw of reach-v3)."""
    counted = []

    def mt1(task, *, seed):
        counted.append((task, seed))
        return SimpleNamespace(train_tasks=list(drawn))

    monkeypatch.setenv(CACHE_VARIABLE, str(tmp_path))
    monkeypatch.setattr(metaworld, "MT1", mt1)
    task_configurations.cache_clear()
    yield counted
    task_configurations.cache_clear()


def kept_file(tmp_path):
    (path,) = tmp_path.glob("metaworld-*/reach-v3-seed0.json")
    return path


def test_the_first_process_draws_and_keeps_the_next_reads_them(draws, tmp_path, drawn):
    assert task_configurations("reach-v3") == drawn and draws == [("reach-v3", 0)]
    task_configurations.cache_clear()  # as a new process
    assert task_configurations("reach-v3") == drawn and len(draws) == 1
    assert not [p for p in kept_file(tmp_path).parent.iterdir() if ".tmp-" in p.name]


def test_a_real_draw_kept_and_read_builds_the_same_env(tmp_path, monkeypatch):
    from srtd_torchrl.envs import get_suite

    monkeypatch.setenv(CACHE_VARIABLE, str(tmp_path))
    task_configurations.cache_clear()
    try:
        first = get_suite("mt10").make_env("reach-v3", max_episode_steps=5).reset(seed=0)[0]
        task_configurations.cache_clear()
        second = get_suite("mt10").make_env("reach-v3", max_episode_steps=5).reset(seed=0)[0]
    finally:
        task_configurations.cache_clear()
    assert kept_file(tmp_path).exists() and (first == second).all()


@pytest.mark.parametrize("damage, problem", [
    (lambda kept: kept["configurations"].__setitem__(7, kept["configurations"][6]), "sha256: got"),
    (lambda kept: kept.__setitem__("task", "push-v3"), "task: got 'push-v3', expected 'reach-v3'"),
    (lambda kept: kept.__setitem__("configurations", kept["configurations"][:3]), "sha256: got"),
    (lambda kept: kept.pop("sha256"), "unreadable (KeyError"),
    (None, "unreadable (JSONDecodeError"),
], ids=["swapped-configuration", "another-task", "too-few", "no-checksum", "truncated"])
def test_a_damaged_file_is_drawn_again_and_rewritten(draws, tmp_path, drawn, damage, problem):
    task_configurations("reach-v3")
    path = kept_file(tmp_path)
    if damage is None:
        path.write_text(path.read_text()[:100])
    else:
        kept = json.loads(path.read_text())
        damage(kept)
        path.write_text(json.dumps(kept))
    task_configurations.cache_clear()
    with pytest.warns(ConfigurationCacheWarning, match=re.escape(problem)) as caught:
        assert task_configurations("reach-v3") == drawn
    assert str(path) in str(caught[0].message) and len(draws) == 2
    task_configurations.cache_clear()
    assert task_configurations("reach-v3") == drawn and len(draws) == 2  # the rewritten file is read


def test_a_folder_that_cannot_be_written_is_warned_of_and_the_draw_used(draws, tmp_path, monkeypatch, drawn):
    (tmp_path / "file").write_text("")
    monkeypatch.setenv(CACHE_VARIABLE, str(tmp_path / "file"))
    with pytest.warns(ConfigurationCacheWarning, match=f"{tmp_path / 'file'}/metaworld-.*: cannot keep") as caught:
        assert task_configurations("reach-v3") == drawn
    assert len(caught) == 1


def test_an_empty_setting_keeps_nothing_and_the_default_is_the_user_cache(monkeypatch, tmp_path):
    monkeypatch.setenv(CACHE_VARIABLE, "")
    assert cache_folder() is None
    monkeypatch.delenv(CACHE_VARIABLE)
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path))
    assert cache_folder() == tmp_path / "srtd-torchrl"
    monkeypatch.delenv("XDG_CACHE_HOME")
    monkeypatch.setenv("HOME", str(tmp_path / "home"))
    assert cache_folder() == tmp_path / "home" / ".cache" / "srtd-torchrl"


def test_an_empty_setting_draws_every_time(draws, monkeypatch, tmp_path):
    monkeypatch.setenv(CACHE_VARIABLE, "")
    task_configurations("reach-v3")
    task_configurations.cache_clear()
    task_configurations("reach-v3")
    assert len(draws) == 2 and not list(tmp_path.iterdir())


def test_the_folder_is_named_by_the_metaworld_version(draws, tmp_path, monkeypatch):
    task_configurations("reach-v3")
    monkeypatch.setattr(module.metadata, "version", lambda name: "9.9.9")
    task_configurations.cache_clear()
    task_configurations("reach-v3")
    assert len(draws) == 2 and (tmp_path / "metaworld-9.9.9" / "reach-v3-seed0.json").exists()


def test_the_kept_file_is_readable_as_the_umask_allows(draws, tmp_path):
    previous = os.umask(0o022)
    try:
        task_configurations("reach-v3")
    finally:
        os.umask(previous)
    assert stat.S_IMODE(kept_file(tmp_path).stat().st_mode) == 0o644


def test_a_killed_writers_temporary_file_is_removed_and_a_live_ones_kept(draws, tmp_path):
    folder = tmp_path / f"metaworld-{module.metadata.version('metaworld')}"
    folder.mkdir()
    killed, live = folder / ".reach-v3-seed0.json.tmp-1-aa", folder / ".reach-v3-seed0.json.tmp-2-bb"
    killed.write_text("{")
    live.write_text("{")
    old = time.time() - module.STALE_TEMPORARY_S - 1
    os.utime(killed, (old, old))
    task_configurations("reach-v3")
    assert not killed.exists() and live.exists() and kept_file(tmp_path).exists()


def test_benchmark_configurations_are_metaworlds_mt10_and_kept_apart_from_mt1s(monkeypatch, tmp_path):
    monkeypatch.setenv(CACHE_VARIABLE, str(tmp_path))
    task_configurations.cache_clear()
    module._benchmark.cache_clear()
    try:
        from srtd_torchrl.envs import get_suite

        env = get_suite("mt10").make_env("push-v3", configurations="benchmark", max_episode_steps=10)
        reference = [t for t in metaworld.MT10(seed=0).train_tasks if t.env_name == "push-v3"]
        assert [c.data for c in env.configurations] == [t.data for t in reference]
        own = task_configurations("push-v3", 0, "mt1")
        assert [c.data for c in own] != [t.data for t in reference]  # only reach-v3 shares MT10's
        version = module.metadata.version("metaworld")
        kept = sorted(p.name for p in (tmp_path / f"metaworld-{version}").iterdir())
        assert kept == ["push-v3-mt10-seed0.json", "push-v3-seed0.json"]
        task_configurations.cache_clear()  # read back from disk, not drawn
        monkeypatch.setattr(module, "_benchmark", lambda *a: pytest.fail("drawn again"))
        assert [c.data for c in task_configurations("push-v3", 0, "mt10")] == [t.data for t in reference]
        with pytest.raises(module.EnvError, match="configurations: got 'mt11'"):
            task_configurations("push-v3", 0, "mt11")
        with pytest.raises(module.EnvError, match="configurations: got 'both', expected one of"):
            get_suite("mt10").make_env("push-v3", configurations="both")
    finally:
        task_configurations.cache_clear()


def test_a_file_kept_before_sources_existed_reads_as_mt1(draws, tmp_path, drawn):
    task_configurations("reach-v3", 0)
    task_configurations.cache_clear()
    (path,) = tmp_path.rglob("reach-v3-seed0.json")
    kept = json.loads(path.read_text())
    del kept["source"]
    path.write_text(json.dumps(kept))
    assert [c.data for c in task_configurations("reach-v3", 0)] == [t.data for t in drawn] and len(draws) == 1
