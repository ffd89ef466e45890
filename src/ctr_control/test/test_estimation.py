"""Joint history interpolation used to pair tip samples with joints."""
from __future__ import annotations

import numpy as np
import pytest

from ctr_control.estimation import JointHistory, JointHistoryError


def test_linear_interpolation_between_samples():
    h = JointHistory(2, capacity=4)
    for k in range(6):                       # wraps the ring buffer
        assert h.add(0.01 * k, [k, -2.0 * k])
    assert len(h) == 4
    assert h.at(0.035) == pytest.approx([3.5, -7.0])
    assert h.at(0.05) == pytest.approx([5.0, -10.0])


def test_refuses_what_it_cannot_know():
    h = JointHistory(1, capacity=4, max_extrapolation_s=0.005)
    with pytest.raises(JointHistoryError, match='no joint samples'):
        h.at(0.0)
    for k in range(6):
        h.add(0.01 * k, [k])
    with pytest.raises(JointHistoryError, match='older than'):
        h.at(0.015)                          # dropped out of the buffer
    with pytest.raises(JointHistoryError, match='newer than'):
        h.at(0.07)
    assert h.at(0.053) == pytest.approx([5.0])   # small extrapolation: newest joints


def test_out_of_order_and_nonfinite_rejected():
    h = JointHistory(1)
    assert h.add(1.0, [0.0])
    assert not h.add(1.0, [1.0]) and not h.add(0.5, [1.0]) and not h.add(2.0, [np.nan])
    assert len(h) == 1


def test_a_tip_in_a_gap_of_the_joint_history_is_not_paired():
    h = JointHistory(1, max_gap_s=0.02)
    for t, q in ((0.000, 0.0), (0.004, 0.4), (0.104, 10.4)):     # states lost in between
        assert h.add(t, [q])
    assert h.at(0.002)[0] == pytest.approx(0.2)                  # 4 ms apart: interpolated
    with pytest.raises(JointHistoryError, match='0.1000 s gap'):
        h.at(0.05)
