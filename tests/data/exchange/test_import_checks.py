"""What an import takes from the records a source carries, and what it refuses."""

import pytest

from srtd_torchrl.data.exchange.import_checks import recorded_behavior_policies, recorded_episode_limit
from srtd_torchrl.data.metadata import BehaviorPolicy
from srtd_torchrl.errors import DatasetError


def test_the_recorded_step_limit_is_kept_and_must_fit_the_episodes():
    assert recorded_episode_limit([], longest=9, source="f", record_key="k") == 9
    assert recorded_episode_limit([{"max_episode_steps": 200}], longest=9, source="f", record_key="k") == 200
    with pytest.raises(DatasetError, match=r"^f: k: records max_episode_steps \[5\], expected one integer of at least 9"):
        recorded_episode_limit([{"max_episode_steps": 5}], longest=9, source="f", record_key="k")


def test_recorded_behaviour_policies_are_kept_where_each_used_id_has_one():
    records = [{"behavior_policies": [{"id": 0, "name": "sac-step-0", "success_rate": 0.1},
                                      {"id": 3, "name": "sac-step-40000", "success_rate": 0.9}]}]
    assert recorded_behavior_policies(records, used=[0, 3], fallback="x") == (
        BehaviorPolicy(id=0, name="sac-step-0", success_rate=0.1),
        BehaviorPolicy(id=3, name="sac-step-40000", success_rate=0.9))
    unnamed = (BehaviorPolicy(id=0, name="x-0"), BehaviorPolicy(id=5, name="x-5"))
    assert recorded_behavior_policies(records, used=[0, 5], fallback="x") == unnamed  # id 5 has no record
    assert recorded_behavior_policies([{"behavior_policies": [{"id": 0, "colour": 1}]}], used=[0, 5],
                                      fallback="x") == unnamed
