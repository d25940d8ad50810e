"""Planning pays: MTP at its default horizon beats FCFS and greedy on 30 paired episodes."""

import pytest

from policies.lab.evaluate import evaluate, paired_difference
from restaurant_marl import RestaurantConfig


@pytest.mark.slow
def test_mtp_beats_fcfs_and_greedy_on_paired_seeds():
    """Default 3-table restaurant, seeds 0..29, discount 0.95: the 95% CI of each paired
    difference of discounted returns lies above 0."""
    results = evaluate(RestaurantConfig(), ["fcfs", "greedy", "mtp"], episodes=30, seed=0, workers=2)
    for baseline in ("fcfs", "greedy"):
        diff = paired_difference(results, "mtp", baseline)
        assert diff["n"] == 30 and diff["ci95"][0] > 0, (baseline, diff)
