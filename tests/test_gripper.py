"""Tests of fourpin.gripper: the bijection Pi (Eq. 1), its validation and the spec."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from fourpin.gripper import (
    GripperParams,
    GripperSpec,
    default_spec,
    params_from_pins,
    pins_from_params,
)

SPEC = default_spec()


def _in_range(name):
    lo, hi = SPEC.ranges[name]
    return st.floats(lo, hi, allow_nan=False)


@settings(max_examples=200, deadline=None)
@given(_in_range("p1"), _in_range("p2"), _in_range("q"), _in_range("r"))
def test_pi_round_trip(p1, p2, q, r):
    params = np.array([p1, p2, q, r])
    pins = pins_from_params(params)
    assert pins.shape == (4, 2)
    np.testing.assert_allclose(params_from_pins(pins), params, atol=1e-12)


def test_pin_layout_matches_contract():
    p1, p2, q, r = 0.03, 0.05, 0.04, 0.01
    f = pins_from_params([p1, p2, q, r])
    np.testing.assert_allclose(f[:, 1], [q / 2, q / 2, -q / 2, -q / 2])
    assert np.isclose(np.linalg.norm(f[1] - f[0]), p1)
    assert np.isclose(np.linalg.norm(f[3] - f[2]), p2)
    assert np.isclose((f[0, 0] + f[1, 0]) / 2 - (f[2, 0] + f[3, 0]) / 2, r)
    np.testing.assert_allclose(f.mean(axis=0), [0.0, 0.0], atol=1e-15)


def test_pi_is_vectorised():
    rng = np.random.default_rng(0)
    lo, hi = SPEC.low_high()
    params = rng.uniform(lo, hi, size=(7, 3, 4))
    pins = pins_from_params(params)
    assert pins.shape == (7, 3, 4, 2)
    np.testing.assert_allclose(params_from_pins(pins), params, atol=1e-12)


def test_round_trip_from_pins():
    pins = pins_from_params([0.02, 0.07, 0.06, -0.03])
    np.testing.assert_allclose(pins_from_params(params_from_pins(pins)), pins, atol=1e-12)


@pytest.mark.parametrize("bad, match", [
    (np.zeros((3, 2)), "shape"),
    (np.array([[0, 1], [1, 1.5], [0, -1], [1, -1.0]]), "palm lines"),
    (np.array([[1, 1], [0, 1], [0, -1], [1, -1.0]]) - [0.5, 0], "out of order"),
    (np.array([[0, 1], [1, 1], [0, -1], [1, -1.0]]), "centred"),
])
def test_params_from_pins_rejects_invalid_layouts(bad, match):
    with pytest.raises(ValueError, match=match):
        params_from_pins(bad)


def test_validate_accepts_ranges_and_names_the_bad_parameter():
    lo, hi = SPEC.low_high()
    GripperParams(*lo).validate()
    GripperParams(*hi).validate()
    with pytest.raises(ValueError, match="p2"):
        GripperParams(lo[0], hi[1] + 0.01, lo[2], lo[3]).validate()
    with pytest.raises(ValueError, match="r"):
        GripperParams(lo[0], lo[1], lo[2], lo[3] - 0.01).validate()
    with pytest.raises(ValueError, match="not finite"):
        GripperParams(float("nan"), lo[1], lo[2], lo[3]).validate()


def test_validate_prints_huge_values_briefly():
    with pytest.raises(ValueError, match=r"p1=1e\+308 m is outside \[0.01, 0.08\] m$"):
        GripperParams(1e308, 0.02, 0.05, 0.0).validate()


def test_spec_from_config_is_consistent():
    spec = GripperSpec.from_config()
    assert spec == SPEC
    assert spec.pin_radius > 0
    for name in ("p1", "p2", "q", "r"):
        lo, hi = spec.ranges[name]
        assert lo < hi
    # the palms can open beyond two touching pins
    assert spec.ranges["q"][0] >= 2 * spec.pin_radius
    np.testing.assert_allclose(GripperParams(0.01, 0.02, 0.03, 0.0).as_array(),
                               [0.01, 0.02, 0.03, 0.0])
