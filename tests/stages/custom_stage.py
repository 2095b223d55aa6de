"""A stage a user adds to a method from the command line (``tests/stages/test_pipeline.py``)."""

from pathlib import Path

from srtd_torchrl.stages import Stage, StageContext


class CountTasks(Stage):
    """Reports the tasks of the agent's data, and, after the conditioning, the width of their context."""

    def __init__(self, *, after_conditioning: bool = False) -> None:
        self.after_conditioning = after_conditioning

    def run(self, context: StageContext, folder: Path) -> None:
        data = context.data
        report = {"tasks": int(data["task_id"].unique().numel()), "has_context": "task_context" in data.keys()}
        context.report[f"count_tasks_{'after' if self.after_conditioning else 'before'}"] = report
