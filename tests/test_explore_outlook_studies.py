"""The transition, memory and superspreaders studies: their pipelines at smoke size, each
checked against a physical fact."""
import math

import numpy as np
import pytest

from delay_vicsek_ros.experiments.reproduce import run_definition
from delay_vicsek_ros.experiments.studies import get
from delay_vicsek_ros.theory.memory import response_limit


def _run(name, tmp_path):
    # the figures of the three are drawn by test_explore.py::test_explore_all_smoke
    done = run_definition(get(name), "smoke", cache=False)
    assert all(c.criterion for c in done.claims if c.verdict != "info")
    return done.result


def test_transition_orders_at_low_noise_and_not_at_high_noise(tmp_path):
    res = _run("transition", tmp_path)
    n = max(res["sizes"])
    low = res["points"][("τ=0", n, 0.3)]
    high = res["points"][("τ=0", n, 2.8)]
    assert low["phi"][0] > 0.8 and low["binder"][0] > 0.6       # ordered: G -> 2/3
    assert high["phi"][0] < 0.35                                 # disordered: Φ ~ N^-1/2
    assert all(math.isfinite(p["tau_int"]) and p["tau_int"] > 0 for p in res["points"].values())
    pos = res["snapshots"][("τ=0", "ordered")][1]
    assert pos.shape == (n, 2)


def test_memory_response_and_correlation_are_physical(tmp_path):
    res = _run("memory", tmp_path)
    for name, row in res["rows"].items():
        assert row["var"] == pytest.approx(row["var_direct"], rel=1e-9)     # C(0) = variance
        assert row["R_1"][0] == pytest.approx(1.0, abs=0.05)   # the leaders' own turn, any τ
    g = res["g"]
    assert res["rows"]["τ=0"]["R_inf"][0] == pytest.approx(1.0, abs=0.1)
    assert res["rows"]["τ=2"]["R_inf"][0] == pytest.approx(1 / (1 + 2 * g), rel=0.25)
    assert response_limit(res["n_eff"], 2) == pytest.approx(1 / (1 + 2 * g))


def test_superspreaders_weights_act_and_weighted_leaders_steer_more(tmp_path):
    res = _run("superspreaders", tmp_path)
    a1, a20 = res["alpha"][(5, 1.0, 0)], res["alpha"][(5, 20.0, 0)]
    assert a1[0] == pytest.approx(1.0, abs=0.15)                 # α ≈ 1 at τ = 0 (Fig. 8)
    assert a20[0] > 2 * a1[0]
    t_plain = res["curves"][(0.5, 0, 0, "none")][0]
    t_heavy = res["curves"][(0.5, 0, 5, "connected")][0]
    assert not np.array_equal(t_plain, t_heavy)                  # the weights change the run
