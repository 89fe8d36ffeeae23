"""The other shipped straight walks take their first step on the in-process harness, as ``walk`` does
(test_shipped_walks.py; a file of their own so that the suite's workers share the load): slow_walk (0.2 m/s),
fast_walk (1.0 m/s, with the multibody COG correction and the swing foot held), the paper's impedance walk
(eq. 4-5, 2.4 km/h) and its computed-torque walk (eq. 8-12, 1.2 km/h)."""

from __future__ import annotations

import pytest

from tests.bench.test_shipped_walks import takes_its_first_step


@pytest.mark.parametrize("name", ["slow_walk", "fast_walk", "paper_impedance", "paper_computed_torque"])
def test_the_straight_walks_take_their_first_step(name):
    takes_its_first_step(name)
