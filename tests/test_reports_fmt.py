"""Numbers for people (reports.fmt): values worked out by hand, not read back from the code."""

from __future__ import annotations

import math

from reports import fmt


def test_significant_digits_by_hand():
    assert fmt.force(-9.950000000000003) == "-9.95 N"  # the "rho nominal -9.950000000000003 N"
    assert fmt.force(1234.5) == "1230 N"
    assert fmt.force(9.996) == "10.0 N"  # rounding up adds a digit before the point, not after
    assert fmt.sig(0.000123456, 3) == "0.000123"
    assert fmt.sig(2.4000000000000004) == "2.40"
    assert fmt.sig(123456789.0) == "1.23e+08"


def test_probabilities_and_intervals_two_digits():
    # the "[0.7940927857921769, 1.0]"
    assert fmt.prob_interval(0.95, 0.7940927857921769, 1.0) == "0.95 [0.79, 1]"
    assert fmt.prob_interval(0.0, 0.0, 0.3694166475528192) == "0 [0, 0.37]"
    assert fmt.prob(0.0012345) == "0.0012"


def test_infinity_and_missing_are_words_never_none():
    assert fmt.force(None) == "no data"  # the "None N"
    assert fmt.force(math.nan) == "no data"
    assert fmt.force("inf") == "∞ N" and fmt.sig("-inf") == "-∞"  # verdict.json spells them as strings
    assert fmt.cell(None) == "no data" and fmt.cell(True) == "yes" and fmt.cell([1.23456, None]) == "1.23, no data"
    assert "None" not in fmt.prob_interval(None, None, None)


def test_lengths_in_mm_at_the_edge():
    assert fmt.quantity(-4.3845647527623356e-05, "m") == "-0.0438 mm"
    assert fmt.quantity(0.005, "m") == "5.00 mm"
    assert fmt.quantity(82.48321579840206, "deg") == "82.5°"
    assert fmt.quantity("inf", "m") == "∞" and fmt.quantity("-inf", "deg") == "-∞"


def test_a_setting_is_shown_as_given():
    assert fmt.setting(20.0) == "20" and fmt.setting(0.05) == "0.05" and fmt.setting(None) == "no data"
