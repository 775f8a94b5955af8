"""``analysis/probe_rule_check.py``: what a probe did after its rest point, on records with known answers.

The script's runs are real LAMMPS runs of a finished study's probes
(``analysis/probe_rule_check/``); here its measure of a record after the
rest point is checked on strain histories whose answer is known.
"""

from __future__ import annotations

import numpy as np
import pytest

import probe_rule_check


def test_after_a_rest_point_the_gain_and_the_fastest_rate_over_a_window():
    t = np.linspace(0.0, 1.0, 1001)  # s, 1 ms samples
    g = np.where(t < 0.5, 1e-3 * t, 5e-4)  # creeps at 1e-3 1/s, then rests from 0.5 s
    g = g + np.where(t > 0.8, 2e-6 * (t - 0.8), 0.0)  # and creeps again at 2e-6 1/s from 0.8 s
    res = probe_rule_check.after_rest(t, g, 0.6, 0.1)
    assert res["gained"] == pytest.approx(2e-6 * 0.2, rel=1e-9)
    assert res["fastest_rate"] == pytest.approx(2e-6, rel=1e-6)  # the last 0.1 s, wholly in the second creep
    early = probe_rule_check.after_rest(t, g, 0.3, 0.1)  # from inside the first creep: its rate is the fastest
    assert early["fastest_rate"] == pytest.approx(1e-3, rel=1e-6)
    assert probe_rule_check.after_rest(t, g, 1.0, 0.1) == {"gained": 0.0, "fastest_rate": None}  # nothing after


def test_the_table_names_a_probe_that_flows_when_run_on():
    rows = [{"replica": 2, "name": "probe_s21.79", "sigma": 21.79, "rest_at": 0.21, "long_end": 0.26,
             "long_fate": "flows", "gained": 2.0, "fastest_rate": 40.0, "same_to_rest": True},
            {"replica": 0, "name": "probe_s20.87", "sigma": 20.87, "rest_at": 0.2, "long_end": 0.4,
             "long_fate": "arrests", "gained": 3e-8, "fastest_rate": None, "same_to_rest": False}]
    text = probe_rule_check.table({"study": "s", "probe_rest": [1e-7, 0.1], "probes": rows, "flowed_after_rest": 1})
    assert "2 probes ended at rest; 1 of them flow when run on" in text
    assert "| 2 | probe_s21.79 | 21.79 | 0.21 | 0.26 | flows | 2 | 40 | yes |" in text
    assert text.rstrip().endswith("| arrests | 3e-08 | - | NO |")
