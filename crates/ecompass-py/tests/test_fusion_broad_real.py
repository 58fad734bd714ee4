"""The gyro-aided filters on real motion: the 8 BROAD trials (`../shared/data/broad`, next to the
repository; never copied into it) against VQF on the same samples, scored as issue 16 asks:
defaults, causal from the first sample; movement and rest phases; the mean and the per-trial
median ratio to VQF.

Skipped, with the reason printed, when the data or the `vqf` package are not there.
"""
import os

import numpy as np
import pytest
from conftest import load_script, shared_data

DATA = str(shared_data("broad"))


@pytest.fixture(scope="module")
def tables():
    if not os.path.isdir(DATA):
        pytest.skip(f"real-data check skipped: no BROAD data at {os.path.abspath(DATA)}")
    pytest.importorskip("vqf", reason="real-data check skipped: the vqf package is not installed")
    import ecompass

    broad_eval = load_script("broad_eval")
    rows = {"Ekf": [], "Ukf": []}
    for f in sorted(os.listdir(DATA)):
        if not f.endswith(".csv.gz"):
            continue
        trial = broad_eval.load(os.path.join(DATA, f))
        q_vqf, _ = broad_eval.run_vqf(trial)
        vqf = broad_eval.errors(q_vqf, trial), broad_eval.errors(q_vqf, trial, rest=True)
        for name in rows:
            q = getattr(ecompass, name)(broad_eval.RATE, "ENU").update_batch(trial["gyr"], trial["acc"], trial["mag"])
            rows[name].append(dict(trial=f.split(".")[0], ours=broad_eval.errors(q, trial),
                                   ours_rest=broad_eval.errors(q, trial, rest=True), vqf=vqf[0], vqf_rest=vqf[1]))
    for name, r in rows.items():
        broad_eval.print_fusion_table(r, name.upper())
        assert len(r) == 8, [x["trial"] for x in r]
    return {name: broad_eval.fusion_summary(r) for name, r in rows.items()}


@pytest.mark.parametrize("name", ["Ekf", "Ukf"])
def test_mean_total_is_below_vqf(tables, name):
    s = tables[name]
    assert s["ours"][0] < s["vqf"][0], s


@pytest.mark.parametrize("name", ["Ekf", "Ukf"])
def test_per_trial_median_ratio_to_vqf_is_at_most_0_95(tables, name):
    assert tables[name]["median_ratio"] <= 0.95, tables[name]


@pytest.mark.parametrize("name", ["Ekf", "Ukf"])
def test_mean_inclination_is_at_most_vqf(tables, name):
    s = tables[name]
    assert s["ours"][2] <= s["vqf"][2], s


@pytest.mark.parametrize("name", ["Ekf", "Ukf"])
def test_behind_vqf_on_at_most_2_trials(tables, name):
    assert tables[name]["behind"] <= 2, tables[name]


@pytest.mark.parametrize("name", ["Ekf", "Ukf"])
def test_rest_phases_mean_total_is_at_most_vqf(tables, name):
    s = tables[name]
    assert s["ours_rest"] <= s["vqf_rest"], s
