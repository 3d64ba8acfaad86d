"""Intensity traces through the analog chain: what every scene renders.

:class:`TraceSpec` says how one written trace is made from the laser (coherent sums of
delayed fields, added incoherently); :func:`render` turns a list of them into clean
volts, block by block (:func:`render_plan`: the internal sampling, known before any work
so memory can be checked first, with :func:`available_memory`).  Scenes
(:mod:`.scenes`, :mod:`.scan`, :mod:`.image_scene`) build the specs; this module knows
nothing of them.
"""

from __future__ import annotations

import os
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

from randlidar_cli.simulator.detection import (
    AnalogChain,
    DetectionParams,
    oversampling,
    settle_samples,
)
from randlidar_cli.simulator.laser import Laser, Term, field_blocks

__all__ = ["BLOCK_BUDGET", "MAX_BLOCK", "RenderPlan", "TraceSpec", "available_memory",
           "render", "render_plan"]

#: Working memory allowed for one block of fields (bytes); sets the block length.
BLOCK_BUDGET = 256 * 1024 ** 2
#: Longest block (internal samples): 2**22 keeps the NUFFT's FFT in cache-friendly sizes.
MAX_BLOCK = 1 << 22


@dataclass
class TraceSpec:
    """How one written trace is made from the laser.

    Attributes
    ----------
    label : str
        Record label (``"R1"``, ``"S1"``, ``"Channel 1"``, ...).
    groups : list of list of Term
        Coherent field sums ``|sum_terms E(t - tau)|^2``; the intensities of several
        groups add (an incoherent sum).
    info : dict
        What ``truth.json`` says about the trace (role, channel, delay, distance, ...).
    """

    label: str
    groups: list[list[Term]]
    info: dict = field(default_factory=dict)


@dataclass(frozen=True)
class RenderPlan:
    """Internal sampling of a render: the ADC grid and the finer simulation grid."""

    points: int
    sample_rate: float
    oversample: int
    preroll: int
    block: int
    groups: int
    traces: int

    @property
    def internal_points(self) -> int:
        """Internal samples including the pre-roll."""
        return self.preroll + self.points * self.oversample

    def bytes_needed(self, outputs_per_trace: int = 1) -> int:
        """Estimated peak memory (bytes): clean float32 traces, ADC output, one block."""
        traces = self.traces * self.points
        written = traces * 4 * (1 + outputs_per_trace)  # clean + raw/float copy per output
        working = self.block * (self.groups * 16 * 3 + self.traces * 8 * 3)
        return int(traces * 4 + written + working + 64 * 1024 ** 2)


def render_plan(laser: Laser, traces: Sequence[TraceSpec], detection: DetectionParams,
                sample_rate: float, points: int) -> RenderPlan:
    """Sampling plan of a render (no work done: used to check memory first)."""
    k = oversampling(detection, sample_rate, laser.bandwidth_hz)
    pre = settle_samples(detection, k * sample_rate)
    pre = -(-pre // k) * k
    groups = sum(len(t.groups) for t in traces)
    block = BLOCK_BUDGET // max(1, groups * 48 + len(traces) * 24)
    block = int(min(MAX_BLOCK, max(4096, block)))
    block = max(k, block - block % k)
    return RenderPlan(points, sample_rate, k, pre, block, groups, len(traces))


def render(laser: Laser, traces: Sequence[TraceSpec], detection: DetectionParams,
           sample_rate: float, points: int, t_start: float = 0.0,
           *, nthreads: int = 1) -> np.ndarray:
    """Clean traces in volts after the analog chain (no noise, no ADC yet).

    Parameters
    ----------
    laser : Laser
        The laser realisation.
    traces : sequence of TraceSpec
        What to render.
    detection : DetectionParams
        The chain (only the filters and the volts scale are used here).
    sample_rate : float, Hz
        ADC sample rate.
    points : int
        Samples per trace.
    t_start : float, seconds
        Laser time of the first written sample.
    nthreads : int
        finufft threads (1 for bit-reproducible output).

    Returns
    -------
    numpy.ndarray, float32, shape ``(len(traces), points)``, volts
    """
    plan = render_plan(laser, traces, detection, sample_rate, points)
    k, pre = plan.oversample, plan.preroll
    dt_sim = 1.0 / (k * sample_rate)
    rows: list[np.ndarray] = []
    owner: list[int] = []
    for i, trace in enumerate(traces):
        for group in trace.groups:
            rows.append(laser.static_coefficients(group))
            owner.append(i)
    coeffs = np.vstack(rows)
    owner_arr = np.asarray(owner)
    levels = np.zeros(len(traces))
    np.add.at(levels, owner_arr, np.sum(np.abs(coeffs) ** 2, axis=1))
    chain = AnalogChain(detection, k * sample_rate, len(traces))
    chain.prime(levels)
    out = np.empty((len(traces), points), dtype=np.float32)
    single_owner = all(len(t.groups) == 1 for t in traces)  # row i is trace i
    for start, fields in field_blocks(laser, coeffs, t_start - pre * dt_sim, dt_sim,
                                      plan.internal_points, plan.block, nthreads=nthreads):
        power = fields.real ** 2 + fields.imag ** 2
        if not single_owner:
            summed = np.zeros((len(traces), power.shape[1]))
            np.add.at(summed, owner_arr, power)
            power = summed
        volts = chain.process(power)
        first = max(start, pre)
        first += (-(first - pre)) % k
        stop = start + volts.shape[1]
        if first >= stop:
            continue
        picked = volts[:, first - start::k]
        index = (first - pre) // k
        out[:, index:index + picked.shape[1]] = picked
    return out


def available_memory() -> int:
    """Bytes of memory available to a new allocation (MemAvailable, else physical)."""
    try:
        with open("/proc/meminfo") as handle:
            for line in handle:
                if line.startswith("MemAvailable:"):
                    return int(line.split()[1]) * 1024
    except OSError:
        pass
    try:
        return os.sysconf("SC_AVPHYS_PAGES") * os.sysconf("SC_PAGE_SIZE")
    except (ValueError, OSError, AttributeError):
        return 1 << 62
