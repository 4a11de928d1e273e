"""LocalFrame: lat/lon <-> local ENU through utm."""

import numpy as np
import pytest

from husky_sim.errors import InputError
from husky_sim.geo import LocalFrame


def test_reference_is_the_origin():
    frame = LocalFrame()
    x, y = frame.to_local(frame.latitude, frame.longitude)
    assert abs(x) < 1e-6 and abs(y) < 1e-6


def test_round_trip_within_a_millimetre():
    frame = LocalFrame()
    rng = np.random.default_rng(0)
    x = rng.uniform(-2000, 2000, 200)
    y = rng.uniform(-2000, 2000, 200)
    lat, lon = frame.to_latlon(x, y)
    x2, y2 = frame.to_local(lat, lon)
    assert np.max(np.hypot(x2 - x, y2 - y)) < 1e-3


def test_north_is_plus_y_and_east_is_plus_x():
    frame = LocalFrame()
    x, y = frame.to_local(frame.latitude + 0.001, frame.longitude)
    assert y == pytest.approx(111.0, abs=0.5) and abs(x) < 3.0  # grid convergence ~1.4 deg
    x, y = frame.to_local(frame.latitude, frame.longitude + 0.001)
    assert x == pytest.approx(87.5, abs=0.5)


def test_invalid_reference_is_an_input_error():
    with pytest.raises(InputError, match="latitude"):
        LocalFrame(float("nan"), 0.0)
