"""The lateral modes of a model and their MIL-F-8785C level-1 verdicts (modes.py)."""

import numpy as np
import pytest

from flightid.modes import Mode, classify_lateral_eigenvalues


def test_the_f16s_modes_are_named_and_judged():
    modes = classify_lateral_eigenvalues([-3.9289, 0.0145, complex(-0.6794, 5.1634), complex(-0.6794, -5.1634)])
    assert set(modes) == {"roll", "spiral", "dutch_roll"}
    roll, spiral, dutch = (Mode(name, modes[name]) for name in ("roll", "spiral", "dutch_roll"))
    assert roll.time_constant_s == pytest.approx(0.2545, abs=1e-4) and roll.meets_level1
    assert spiral.meets_level1 and "doubling time 47.8 s" in spiral.describe()    # slow enough to be level 1
    assert dutch.damping == pytest.approx(0.130, abs=1e-3) and not dutch.meets_level1
    assert dutch.frequency_rad_s == pytest.approx(np.hypot(0.6794, 5.1634))


@pytest.mark.parametrize("real, level1", [(0.0, True), (0.05, True), (0.06, False), (-0.01, True)])
def test_the_spiral_verdict_follows_its_doubling_time(real, level1):
    # stable, neutral, or doubling in at least 12 s (ln 2 / 0.05 = 13.9 s; / 0.06 = 11.6 s)
    spiral = Mode("spiral", complex(real, 0.0))
    assert spiral.meets_level1 is level1
    assert spiral.describe()                                    # a neutral spiral printed a ZeroDivisionError
