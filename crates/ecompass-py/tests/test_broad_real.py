"""The eCompass on real motion: the 8 BROAD trials (`../shared/data/broad`, next to the
repository; never copied into it), scored as issue 14 asks, beside the raw per-sample heading.

Skipped, with the reason printed, when the data are not there.
"""
import os

import pytest
from conftest import load_script, shared_data

DATA = str(shared_data("broad"))


@pytest.fixture(scope="module")
def table():
    if not os.path.isdir(DATA):
        pytest.skip(f"real-data check skipped: no BROAD data at {os.path.abspath(DATA)}")
    broad_eval = load_script("broad_eval")
    rows = broad_eval.ecompass_table(DATA)
    broad_eval.print_ecompass_table(rows)
    assert len(rows) == 8, [r["trial"] for r in rows]
    return rows


def _mean(rows, key):
    return sum(r[key] for r in rows) / len(rows)


def test_mean_movement_heading_is_at_most_three_quarters_of_the_raw(table):
    ratio = _mean(table, "moving") / _mean(table, "raw_moving")
    assert ratio <= 0.75, ratio


def test_no_trial_is_worse_than_the_raw_heading_plus_1_degree(table):
    for r in table:
        assert r["moving"] <= r["raw_moving"] + 1.0, r


def test_slow_rotation_is_at_most_0_6_of_the_raw(table):
    (r,) = [r for r in table if "slow_rotation" in r["trial"]]
    assert r["moving"] <= 0.6 * r["raw_moving"], r


def test_rest_heading_is_at_most_0_35_of_the_raw(table):
    ratio = _mean(table, "rest") / _mean(table, "raw_rest")
    assert ratio <= 0.35, ratio
