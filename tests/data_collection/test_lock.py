import pytest

from data_collection.lock import CollectorBusyError, TaskLock


def test_second_collector_on_the_same_task_is_refused(tmp_path):
    with TaskLock(tmp_path):
        with pytest.raises(CollectorBusyError, match="another collector is working on this task"):
            with TaskLock(tmp_path):
                pass
    with TaskLock(tmp_path):  # released on exit
        pass
