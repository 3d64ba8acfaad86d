import math

import click
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from randlidar_cli.cli.options import Quantity
from randlidar_cli.units import format_quantity, parse_quantity


@pytest.mark.parametrize(
    "text, unit, expected",
    [
        ("200ns", "s", 200e-9),
        ("1.5GHz", "Hz", 1.5e9),
        ("30cm", "m", 0.30),
        ("16 cm", "m", 0.16),
        ("128GS/s", "Hz", 128e9),
        ("2e-9", "s", 2e-9),
        ("1ms", "s", 1e-3),
        ("10us", "s", 10e-6),
        ("10µs", "s", 10e-6),
        ("-2dB", "dB", -2.0),
        ("375MHz", "Hz", 375e6),
        ("9.8mm", "m", 9.8e-3),
        (".5ps", "s", 0.5e-12),
    ],
)
def test_parse_quantity(text, unit, expected):
    assert math.isclose(parse_quantity(text, unit), expected, rel_tol=1e-12)


@pytest.mark.parametrize("text, unit", [("200x", "s"), ("ns", "s"), ("2 meters", "m"),
                                        ("1.5GHz", "s"), ("30 cm cm", "m"), ("nan", "s"),
                                        ("1e999s", "s"), ("5kdB", "dB"), ("", "s")])
def test_malformed_quantities_are_rejected(text, unit):
    with pytest.raises((ValueError, KeyError)):
        parse_quantity(text, unit)


def test_click_type_gives_usage_error():
    q = Quantity("s", positive=True)
    assert q.convert("200ns", None, None) == pytest.approx(2e-7)
    with pytest.raises(click.BadParameter):
        q.convert("200 parsecs", None, None)
    with pytest.raises(click.BadParameter):
        q.convert("-1ns", None, None)


@settings(deadline=None)  # no timing assertions on a shared, loaded machine
@given(st.floats(min_value=1e-14, max_value=1e12, allow_nan=False))
def test_format_then_parse_round_trips(value):
    text = format_quantity(value, "s", digits=12).replace(" ", "")
    assert math.isclose(parse_quantity(text, "s"), value, rel_tol=1e-9)


def test_format_quantity_prefixes():
    assert format_quantity(2e-7, "s") == "200 ns"
    assert format_quantity(375e6, "Hz") == "375 MHz"
    assert format_quantity(0.0016, "m") == "1.6 mm"
    assert format_quantity(None, "m") == "—"
