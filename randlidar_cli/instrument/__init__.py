"""Reading waveforms from an instrument on the LAN (``randlidar acquire``).

:func:`acquisitions` opens a VISA resource (:mod:`~randlidar_cli.instrument.visa`),
identifies and sets up a Keysight Infiniium/UXR (:mod:`~randlidar_cli.instrument.infiniium`)
and yields one checked :class:`~randlidar_cli.instrument.infiniium.Acquisition` after
another; :mod:`~randlidar_cli.instrument.capture` turns each into a capture file.  The
answers are parsed and checked in :mod:`~randlidar_cli.instrument.scpi`.
"""

from __future__ import annotations

from collections.abc import Callable, Iterator

from randlidar_cli.instrument.infiniium import Acquisition, Identity, Infiniium
from randlidar_cli.instrument.scpi import InstrumentError

__all__ = ["Acquisition", "Identity", "InstrumentError", "acquisitions"]


def acquisitions(resource: str, channels: tuple[int, ...], count: int, *,
                 timeout: float = 10.0,
                 stale: Callable[[list[str]], None] | None = None) -> Iterator[Acquisition]:
    """Digitize ``channels`` ``count`` times; yield each acquisition once it is checked.

    Parameters
    ----------
    resource : str
        VISA resource, e.g. ``TCPIP0::uxr.lab::5025::SOCKET``.
    channels : tuple of int
        Channel numbers (``CHANnel<n>``), in the order the records are stored.
    count : int
        Number of acquisitions.
    timeout : float, s
        How long any one answer may take (an acquisition's ``*OPC?`` included).
    stale : callable, optional
        Called with the error-queue entries an earlier session left (cleared).

    Raises
    ------
    InstrumentError
        The first fault (no answer, an error in the queue, a bad block, ...): one line
        naming the resource; the acquisition it happened in is not yielded.
    """
    from randlidar_cli.instrument.visa import open_session

    session = open_session(resource, timeout)
    try:
        scope = Infiniium(session)
        identity = scope.identify()
        left = scope.configure()
        if left and stale is not None:
            stale(left)
        for _ in range(count):
            yield scope.acquire(identity, channels)
    finally:
        session.close()
