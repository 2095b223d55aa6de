import dataclasses

import pytest
from hydra import compose, initialize_config_module

from srtd_torchrl.config import CONFIG_MODULE
from srtd_torchrl.data import MixSpec, load_mix
from srtd_torchrl.data.named_mixes import available_mixes, named_mix
from srtd_torchrl.envs import get_suite
from srtd_torchrl.errors import MixError
from tests.conftest import write_synthetic

TASKS = get_suite("mt10").tasks
TABLE1 = ["mr10", "rp10", "me10", "mr7_me3", "mr5_rp3_me2", "mr5_me5", "mr4_rp3_me3", "mr3_me7", "rp7_me3", "rp5_me5"]


def test_every_table1_mix_and_mixepi_exist_and_fit_mt10():
    assert set(TABLE1) | {"mixepi10"} <= set(available_mixes())
    for name in TABLE1 + ["mixepi10"]:
        spec = named_mix(name)
        assignment = spec.assign(TASKS)
        assert list(assignment) == list(TASKS)
        for quality, count in spec.counts.items():
            assert list(assignment.values()).count(quality) == count


def test_mixes_compose_through_hydra():
    with initialize_config_module(config_module=CONFIG_MODULE, version_base="1.3"):
        cfg = compose(overrides=["+dataset=mr4_rp3_me3", "+env=mt10"])
    assert MixSpec.from_config(cfg.dataset).label == "MR 4, RP 3, ME 3"
    assert cfg.env.name == "mt10"


def test_ordered_rule_fills_in_suite_order():
    assignment = named_mix("mr7_me3").assign(TASKS)
    assert [assignment[t] for t in TASKS] == ["MR"] * 7 + ["ME"] * 3


def test_shuffled_rule_is_deterministic_and_seed_dependent():
    a = MixSpec.parse("MR 5, ME 5", suite="mt10", rule="shuffled", seed=1).assign(TASKS)
    b = MixSpec.parse("MR 5, ME 5", suite="mt10", rule="shuffled", seed=1).assign(TASKS)
    c = MixSpec.parse("MR 5, ME 5", suite="mt10", rule="shuffled", seed=2).assign(TASKS)
    assert a == b and a != c and list(a.values()).count("MR") == 5


def test_overrides_pin_tasks_and_count_toward_their_quality():
    spec = MixSpec.parse("MR 5, RP 3, ME 2", suite="mt10", overrides={"reach-v3": "ME", "window-close-v3": "MR"})
    assignment = spec.assign(TASKS)
    assert assignment["reach-v3"] == "ME" and assignment["window-close-v3"] == "MR"
    assert sorted(assignment.values()) == sorted(["MR"] * 5 + ["RP"] * 3 + ["ME"] * 2)


@pytest.mark.parametrize(
    "build, match",
    [
        (lambda: MixSpec.parse("MR 5, RP 3", suite="mt10").assign(TASKS), "adds up to 8, expected 10"),
        (lambda: MixSpec.parse("MR 5, XX 5", suite="mt10"), "counts.XX: unknown quality"),
        (lambda: MixSpec.parse("MR five", suite="mt10"), "cannot parse 'MR five'"),
        (lambda: MixSpec.parse("MR 5, MR 5", suite="mt10"), "counts.MR: given twice"),
        (lambda: MixSpec.parse("MR 10", suite="mt10", overrides={"reach-v3": "ME"}), "overrides.reach-v3: quality 'ME'"),
        (lambda: MixSpec.parse("MR 10", suite="mt10", overrides={"reach": "MR"}).assign(TASKS), "overrides.reach: unknown task"),
        (lambda: MixSpec.parse("MR 9, ME 1", suite="mt10", overrides={"reach-v3": "ME", "push-v3": "ME"}).assign(TASKS),
         "more tasks pinned to ME"),
        (lambda: MixSpec.parse("MR 10", suite="mt10", rule="random"), "rule: got 'random'"),
        (lambda: MixSpec.from_config({"name": "x", "suite": "mt10", "counts": {"MR": -1}}), "counts.MR: got -1"),
        (lambda: MixSpec.from_config({"name": "x", "suite": "mt10", "counts": {"MR": 10}, "qualty": 1}), "qualty: unknown key"),
        (lambda: MixSpec.from_config({"name": "x", "counts": {"MR": 10}}), "suite: missing"),
        (lambda: MixSpec.from_config({"name": "x", "suite": "mt10", "counts": "MR 10"}), "counts: got 'MR 10'"),
        (lambda: named_mix("mr11"), "no mix 'mr11'"),
    ],
)
def test_malformed_mixes_fail_with_the_key(build, match):
    with pytest.raises(MixError, match=match):
        build()


def test_load_mix_lists_every_missing_dataset_before_loading(store):
    write_synthetic(store, "reach-v3", "MR")
    with pytest.raises(MixError, match="9 dataset.s. missing") as err:
        load_mix(store, named_mix("mr10"))
    assert "push-v3/MR" in str(err.value) and "reach-v3/MR" not in str(err.value)


def _fill(store, spec):
    for i, (task, quality) in enumerate(spec.assign(TASKS).items()):
        write_synthetic(store, task, quality, episodes=2, seed=i)


def test_load_mix_joins_tasks_with_global_episode_ids_and_quality(store):
    spec = named_mix("mr5_rp3_me2")
    _fill(store, spec)
    mix = load_mix(store, spec, gamma=0.9)
    data = mix.data
    assert data.batch_size == (10 * 12,)
    assert data["task_id"].unique().tolist() == list(range(10))
    assert data["global_episode"].unique().tolist() == list(range(20))
    first = data[:7]
    expected = sum(0.9**t * r for t, r in enumerate(first["next", "reward"].squeeze(-1).tolist()))
    assert first["quality"].squeeze(-1).tolist() == pytest.approx([expected] * 7, rel=1e-5)
    assert mix.assignment["window-close-v3"] == "ME"


def test_load_mix_refuses_wrong_suite_and_mismatched_dims(store):
    spec = named_mix("mr10")
    with pytest.raises(MixError, match="the mix is for 'mt10', the run uses env 'mt50'"):
        load_mix(store, spec, suite="mt50")
    _fill(store, spec)
    write_synthetic(store, "push-v3", "MR", overwrite=True, obs_dim=12)
    with pytest.raises(MixError, match="observation_dim: got 12, expected 39"):
        load_mix(store, spec)


@pytest.mark.parametrize("key, value, shown", [("max_episode_steps", 30, "30"), ("behavior_source", "sac", "'sac'"),
                                               ("reward_transform", "scaled", "'scaled'"),
                                               ("extra.benchmark_seed", 1, "1"),
                                               ("extra.configurations", "benchmark", "'benchmark'")])
def test_a_mix_whose_datasets_disagree_on_what_defines_them_is_refused(tmp_path, key, value, shown):
    from srtd_torchrl.data import DatasetStore
    from tests.conftest import metadata_for, synthetic_episode

    store = DatasetStore(tmp_path)
    spec = named_mix("mr10")
    tasks = list(spec.assign(get_suite("mt10").tasks))
    for i, task in enumerate(tasks):
        meta = dataclasses.replace(metadata_for(task, "MR", seed=i), extra={"benchmark_seed": 0})
        if i == 3:
            field = key.removeprefix("extra.")
            meta = dataclasses.replace(meta, **({"extra": {**meta.extra, field: value}} if key.startswith("extra.")
                                                else {key: value}))
        store.write([synthetic_episode(5, seed=i)], meta)
    with pytest.raises(MixError, match=rf"{tasks[3]}/MR/dataset.json: {key}: got {shown}, expected .* as "
                                       rf".*{tasks[0]}/MR/dataset.json has: a mix's datasets must agree on it"):
        load_mix(store, spec)
