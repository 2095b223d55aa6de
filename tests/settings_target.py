"""A user's own ``_target_``, whose signature declares its settings' ranges (``tests/test_config_checks.py``)."""

from srtd_torchrl.settings import Fraction, checked


@checked
class Threshold:
    """Keeps ``level``, a number in [0, 1]."""

    def __init__(self, *, level: Fraction = 0.5) -> None:
        self.level = level
