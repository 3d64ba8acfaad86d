"""Targets a whole number of cavity round trips from a stronger one: maybe no target.

A many-mode laser's intensity correlation revives at multiples of the cavity round trip
``T = 1 / FSR``: strongly in a nearly degenerate cavity (the paper's Fig. 1c), weakly in a
detuned one.  Each transverse mode's own comb of longitudinal modes beats at exact
multiples of the FSR, so the correlation at ``k T`` is about
``|sum_m w_m exp(2 pi i k delta_m / FSR)|^2 / (sum_m w_m)^2`` (``w_m`` the mode powers at
the detector, ``delta_m`` their offsets within the FSR): ~0.03 for the appendix's laser,
small beside the ~0.035 background of one 200 ns window, but not beside the background of
a long average, which falls as ``1/sqrt(windows)``.  An echo's correlation with its
reference carries the same revivals at ``tau +- k T``, where they look like further
targets.  The round trip is the user's to give (``range --round-trip``): a detuned
cavity's spectrum shows no comb to measure it from, and reading it off the targets'
spacing would assume what is to be shown.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

from randlidar_cli.analysis.peaks import Target


@dataclass(frozen=True)
class Revival:
    """A target that sits ``round_trips`` cavity round trips from a stronger target.

    Attributes
    ----------
    distance_m, lag_s : float, metres and seconds
        The suspect target.
    of_distance_m, of_lag_s : float, metres and seconds
        The stronger target it may be a revival of.
    round_trips : int
        ``k`` (negative: before the stronger target).
    mismatch_s : float, seconds
        ``(lag_s - of_lag_s) - k T``.
    """

    distance_m: float
    lag_s: float
    of_distance_m: float
    of_lag_s: float
    round_trips: int
    mismatch_s: float

    def summary(self) -> dict:
        """JSON-ready dict (SI, unit-suffixed keys)."""
        return {"distance_m": self.distance_m, "lag_s": self.lag_s,
                "of_distance_m": self.of_distance_m, "of_lag_s": self.of_lag_s,
                "round_trips": self.round_trips, "mismatch_s": self.mismatch_s}


def revivals(targets: Sequence[Target], round_trip_s: float) -> list[Revival]:
    """The targets lying a whole number of round trips from a stronger target.

    A target (after the first) is flagged when its lag differs from that of a stronger
    target (earlier in ``targets``, strongest first) by ``k T`` (``k != 0``) to within
    half the stronger peak's FWHM: closer than that the two cannot be told apart.

    Parameters
    ----------
    targets : sequence of Target
        Detected targets, strongest first (:func:`~randlidar_cli.analysis.peaks.find_targets`).
    round_trip_s : float, seconds
        Cavity round-trip time ``T = 1 / FSR`` (positive).

    Returns
    -------
    list of Revival
        In the order of ``targets``; each against the strongest target it matches.

    Raises
    ------
    ValueError
        A round trip that is not a positive finite number.
    """
    if not (math.isfinite(round_trip_s) and round_trip_s > 0):
        raise ValueError(f"the round trip must be a positive time, got {round_trip_s!r}")
    found = []
    for i, target in enumerate(targets):
        for stronger in targets[:i]:
            diff = target.lag_s - stronger.lag_s
            k = round(diff / round_trip_s)
            mismatch = diff - k * round_trip_s
            width = stronger.fwhm_s if math.isfinite(stronger.fwhm_s) else 0.0
            if k != 0 and abs(mismatch) <= 0.5 * width:
                found.append(Revival(target.distance_m, target.lag_s, stronger.distance_m,
                                     stronger.lag_s, int(k), float(mismatch)))
                break
    return found
