import math

import pytest

from urbandrive.metrics import EpisodeRecord, EpisodeTracker, format_summary, summarize


def test_summary_counts_success_and_infractions_per_km():
    records = [EpisodeRecord(10.0, 100, 500.0, 5.0, "time_limit", 0.2, 1.0, road_covered=480.0,
                             success=True),
               EpisodeRecord(5.0, 50, 1500.0, 4.0, "off_road", 0.4, 1.0, road_covered=20.0)]
    summary = summarize(records)
    assert summary["success_rate"] == 0.5 and summary["total_km"] == 2.0
    assert summary["infractions_per_km"]["off_road"] == 0.5
    assert summary["infractions_per_km"]["wrong_way"] == 0.0
    assert summary["lateral_rmse"] == pytest.approx(math.sqrt((0.04 + 0.16) / 2))
    assert summary["road_covered_mean"] == 250.0
    assert "off_road 0.50" in format_summary(summary)


def test_tracker_ends_on_termination_or_truncation():
    tracker = EpisodeTracker()
    info = {"speed": 2.0, "lateral_offset": 0.5, "distance": 3.0}
    assert tracker.update(1.0, False, False, info) is None
    record = tracker.update(2.0, False, True, {**info, "reason": "time_limit", "success": True,
                                               "road_covered": 2.5})
    assert record.episode_return == 3.0 and record.length == 2 and record.success
    assert record.road_covered == 2.5
    assert record.lateral_rmse == pytest.approx(0.5) and record.mean_speed == 2.0
    with pytest.raises(ValueError):
        summarize([])


def test_success_is_the_envs_verdict_not_the_time_limit_alone():
    """A time-limit episode the env did not call a success (circling) is not one."""
    tracker = EpisodeTracker()
    info = {"speed": 4.0, "lateral_offset": 0.5, "distance": 409.0, "road_covered": 30.0,
            "reason": "time_limit", "success": False}
    record = tracker.update(1.0, False, True, info)
    assert record.reason == "time_limit" and not record.success
    assert summarize([record])["success_rate"] == 0.0
