"""What a ranging analysis is asked, written once: :class:`RangingOptions` (and the
:class:`Calibration` that sets its zero offset).

``randlidar range``, ``image`` and ``sweep`` build one from their options (the click
defaults are read from here), the public calls (``rl.range_pair``, ``rl.calibrate``,
``rl.image``, ``rl.sweep`` and the campaign calls of :mod:`randlidar_cli.batch`) take it or
its fields as keywords of the same names, and :meth:`RangingOptions.analysis_kwargs` is
the one translation into the keywords of the analyses
(:func:`randlidar_cli.analysis.ranging.range_pair` and the batched image path).  SI
throughout; this module imports nothing heavy, so the command line can read its defaults
at start-up.
"""

from __future__ import annotations

from dataclasses import dataclass, fields, replace
from pathlib import Path
from typing import Any


@dataclass(frozen=True)
class Calibration:
    """A zero offset measured on a target at a known distance (``rl.calibrate``).

    Attributes
    ----------
    offset_s : float, seconds
        The zero offset ``tau0`` in ``D = c (tau - tau0) / (2 n_g)``.
    at_m : float, metres
        The known distance.
    source : Path or None
        The calibration capture (an input of every result ranged with it).
    """

    offset_s: float
    at_m: float
    source: Path | None = None


@dataclass(frozen=True)
class RangingOptions:
    """The options of every ranging analysis, in SI.

    Attributes
    ----------
    window : float or None, seconds
        Window length (e.g. ``200e-9``); ``None``: one window per record or segment.
    min_distance, max_distance : float or None, metres
        Range gate; ``None``: ``D >= 0`` and lag ``<= N dt / 2``.
    offset : float, seconds
        Zero offset ``tau0`` in ``D = c (tau - tau0) / (2 n_g)`` (replaced by the
        calibration's when one is given).
    group_index : float
        Group index ``n_g`` of the path (1: vacuum; 1.000273 for air at 1064 nm, 15 C).
    method : {"gaussian", "parabolic", "fft"}
        Sub-sample peak method.
    threshold : float, dB
        Detection threshold on the peak-sidelobe ratio.
    tolerance : float, metres
        Detection window around the median distance (or the truth).
    resample : bool
        Resample to the finer sample interval when signal and reference differ.
    lowpass : float or None, hertz
        Low-pass both traces at this frequency before correlating.
    calibration : Calibration or None
        Sets ``tau0`` (:attr:`tau0`) and adds its capture to the inputs.
    """

    window: float | None = None
    min_distance: float | None = None
    max_distance: float | None = None
    offset: float = 0.0
    group_index: float = 1.0
    method: str = "gaussian"
    threshold: float = 3.0
    tolerance: float = 0.01
    resample: bool = False
    lowpass: float | None = None
    calibration: Calibration | None = None

    @classmethod
    def of(cls, options: RangingOptions | None = None, **keywords: Any) -> RangingOptions:
        """``options`` (default: the defaults) with ``keywords`` replacing its fields.

        Raises
        ------
        TypeError
            A keyword that is no field (named, with the fields there are).
        """
        unknown = sorted(set(keywords) - set(names()))
        if unknown:
            raise TypeError(f"unknown ranging option(s) {', '.join(unknown)} (known: "
                            f"{', '.join(names())})")
        return replace(options or cls(), **keywords)

    @property
    def tau0(self) -> float:
        """The zero offset in seconds: the calibration's, else :attr:`offset`."""
        return self.offset if self.calibration is None else self.calibration.offset_s

    def analysis_kwargs(self, *, with_offset: bool = True) -> dict[str, Any]:
        """The keywords of the ranging analyses (unit-suffixed SI names), the one
        translation: ``window_s``, ``min_distance_m``, ``max_distance_m``, ``n_group``,
        ``threshold_db``, ``method``, ``tolerance_m``, ``resample``, ``lowpass_hz`` and,
        with ``with_offset``, ``offset_s`` (:attr:`tau0`)."""
        out = dict(resample=self.resample, window_s=self.window,
                   min_distance_m=self.min_distance, max_distance_m=self.max_distance,
                   n_group=self.group_index, threshold_db=self.threshold,
                   method=self.method, tolerance_m=self.tolerance, lowpass_hz=self.lowpass)
        if with_offset:
            out["offset_s"] = self.tau0
        return out


def names() -> tuple[str, ...]:
    """The field names of :class:`RangingOptions`, in order."""
    return tuple(f.name for f in fields(RangingOptions))
