"""A method's stages are built in their listed order, checked against each other and run in their phase."""

import pytest
from omegaconf import OmegaConf

from srtd_torchrl.errors import SrtdError
from srtd_torchrl.stages import EmbeddingStage, ImaginaryDemonstrations, TaskRewards, build_stages, check_stages
from srtd_torchrl.train import run_training
from tests.train_fixtures import synthetic_mt10_store, train_cfg


@pytest.fixture(scope="module")
def store(tmp_path_factory):
    return synthetic_mt10_store(tmp_path_factory.mktemp("store"))


@pytest.mark.parametrize(("method", "stages"), [
    ("td3bc", []), ("cds", ["task_rewards"]), ("te", ["quality", "embedding"]), ("srtd", ["quality", "embedding"]),
    ("srtd_hca", ["quality", "embedding"]), ("srtd_id", ["quality", "embedding", "imaginary"]),
])
def test_each_method_lists_its_stages_in_the_order_they_run(store, method, stages):
    built = build_stages(train_cfg(store.root, f"method={method}").method)
    assert list(built) == stages


def test_the_quality_stage_of_srtd_hca_replaces_srtds_in_place(store):
    built = build_stages(train_cfg(store.root, "method=srtd_hca").method)
    assert type(built["quality"]).__name__ == "HindsightQuality" and built["quality"].steps > 0


def test_a_stage_whose_needs_come_later_is_refused():
    stages = {"imaginary": ImaginaryDemonstrations(), "embedding": EmbeddingStage()}
    with pytest.raises(SrtdError, match=r"stages.imaginary: needs \['embedding', 'skills'\], which no stage before it"):
        check_stages(stages, conditioning="embedding", where="conf/method/x.yaml")
    with pytest.raises(SrtdError, match=r"stages.embedding: needs \['quality'\]"):
        check_stages({"embedding": EmbeddingStage()}, conditioning="embedding", where="conf/method/x.yaml")


def test_a_conditioning_a_stage_cannot_work_with_is_refused():
    with pytest.raises(SrtdError, match=r"conditioning: got 'embedding', but stage 'task_rewards' expects one of"):
        check_stages({"task_rewards": TaskRewards()}, conditioning="embedding", where="conf/method/x.yaml")


def test_a_target_that_is_not_a_stage_is_refused():
    method = OmegaConf.create({"name": "x", "conditioning": "one_hot", "stages": {"odd": {"_target_": "builtins.dict"}}})
    with pytest.raises(SrtdError, match=r"^conf/method/x.yaml: stages.odd._target_: got dict, expected a srtd_torchrl"):
        build_stages(method)


def test_a_custom_stage_joins_a_method_from_the_command_line_and_reports_into_the_results(store, tmp_path):
    target = "tests.stages.custom_stage.CountTasks"
    cfg = train_cfg(store.root, f"+method.stages.before._target_={target}", f"+method.stages.after._target_={target}",
                    "+method.stages.after.after_conditioning=true")
    results = run_training(cfg, tmp_path, progress=False)
    assert results["count_tasks_before"] == {"tasks": 10, "has_context": False}
    assert results["count_tasks_after"] == {"tasks": 10, "has_context": True}  # after the conditioning wrote it


def test_imagined_demonstrations_on_an_embedding_without_skill_networks_are_refused_before_any_work(store, tmp_path):
    cfg = train_cfg(store.root, "method=te", "+stage@method.stages.imaginary=imaginary")
    with pytest.raises(SrtdError, match=r"stages.imaginary: needs \['skills'\], which no stage before it provides"):
        run_training(cfg, tmp_path, progress=False)
    assert not (tmp_path / "embedding").exists()
