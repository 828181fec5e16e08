"""tools/tune_baseline.py: the coordinate search that chooses the baseline's crazyflie-pid constants."""

import importlib.util
from pathlib import Path

import pytest

SPEC = importlib.util.spec_from_file_location("tune_baseline", Path(__file__).parents[1] / "tools" / "tune_baseline.py")
tune = importlib.util.module_from_spec(SPEC)
SPEC.loader.exec_module(tune)


def test_the_search_moves_one_constant_at_a_time_to_a_strictly_better_score():
    calls = []

    def score(s):  # most landings at a = 2, smallest offset at b = 0.3; c only matters with a = 3
        calls.append(dict(s))
        return (10 - abs(s["a"] - 2), abs(s["b"] - 0.3) + (s["c"] or 0) * (s["a"] == 3))

    best, seen = tune.coordinate_search(score, {"a": 0, "b": 0.0, "c": None},
                                        {"a": [0, 1, 2, 3], "b": [0.0, 0.3, 0.6], "c": [None, 1.0]}, passes=3)
    assert best == {"a": 2, "b": 0.3, "c": None}
    assert len(calls) == len(seen) == len({tuple(sorted(c.items())) for c in calls})  # each setting flown once
    assert seen[(("a", 2), ("b", 0.3), ("c", None))] == (10, 0.0)


def test_a_tie_keeps_the_setting_held_and_landings_within_the_tolerance_count_as_as_many():
    best, _ = tune.coordinate_search(lambda s: (1, 0.0), {"a": 1}, {"a": [0, 1, 2]}, passes=2)
    assert best == {"a": 1}
    scores = {0: (1499, 3.52), 1: (1498, 3.44), 2: (1495, 3.30)}  # one landing more is noise; three are not
    best, _ = tune.coordinate_search(lambda s: scores[s["a"]], {"a": 1}, {"a": [0, 1, 2]}, passes=1, tolerance=2)
    assert best == {"a": 1}
    assert tune.beats((1499, 3.52), (1498, 3.44), 0) and not tune.beats((1499, 3.52), (1498, 3.44), 2)
    assert tune.beats((1502, 9.0), (1498, 3.44), 2)


def test_every_candidate_is_a_valid_baseline_constant():
    from tornadodrone.profiles import BaselineTuning

    for name, values in tune.CANDIDATES.items():
        for value in values:
            BaselineTuning.model_validate({name: value})
    with pytest.raises(ValueError):
        BaselineTuning.model_validate({"lookahead_s": -1})


def test_a_scenario_with_no_landing_adds_nothing_to_the_mean_offset():
    rows = [{"landed": 3, "offset_cm": 2.0}, {"landed": 1, "offset_cm": 6.0}, {"landed": 0, "offset_cm": float("nan")}]
    assert tune.total(rows) == (4, 3.0)  # its NaN mean offset would have made every comparison false
