"""One Keysight Infiniium/UXR acquisition over SCPI, every answer checked.

Only documented Infiniium commands are sent: ``*IDN?``, ``:SYSTem:HEADer OFF``,
``:WAVeform:FORMat WORD``, ``:WAVeform:BYTeorder LSBFirst``, ``:WAVeform:STReaming
OFF``, ``:DIGitize CHANnel<n>,...``, ``*OPC?``, ``:WAVeform:SOURce CHANnel<n>``,
``:WAVeform:PREamble?``, ``:WAVeform:DATA?`` and ``:SYSTem:ERRor?``.  The error queue is
read after the set-up and after every acquisition; an entry there, an answer that is
not what the command documents, a block shorter or longer than its preamble announces,
or no answer within the timeout is an :class:`~randlidar_cli.instrument.scpi.InstrumentError`
(one line naming the resource), and the acquisition is not returned.
"""

from __future__ import annotations

from dataclasses import dataclass

from randlidar_cli.instrument import scpi
from randlidar_cli.instrument.scpi import InstrumentError, Preamble, ReplyError

#: How many entries of the error queue are read at most (a queue that never empties).
MAX_ERRORS = 32


@dataclass(frozen=True)
class Identity:
    """The answer to ``*IDN?``: manufacturer, model, serial, firmware, and as sent."""

    manufacturer: str
    model: str
    serial: str
    firmware: str
    text: str


@dataclass(frozen=True)
class ChannelRecord:
    """One channel of one acquisition: its preamble and its WORD codes (little-endian)."""

    channel: int
    preamble: Preamble
    codes: bytes


@dataclass(frozen=True)
class Acquisition:
    """What one ``:DIGitize`` gave: every channel asked for, in the order asked."""

    identity: Identity
    resource: str
    records: tuple[ChannelRecord, ...]


class Infiniium:
    """An Infiniium/UXR behind a :class:`~randlidar_cli.instrument.visa.Session`."""

    def __init__(self, session) -> None:
        self.session = session
        self.resource = session.resource

    def fail(self, message: str) -> InstrumentError:
        return InstrumentError(self.resource, message)

    def identify(self) -> Identity:
        """``*IDN?``, checked."""
        text = self.session.query("*IDN?")
        try:
            return Identity(*scpi.parse_identity(text), text.strip())
        except ReplyError as exc:
            raise self.fail(str(exc)) from None

    def errors(self) -> list[str]:
        """Empty the error queue (``:SYSTem:ERRor?`` until 0): its entries, as sent."""
        found = []
        for _ in range(MAX_ERRORS):
            text = self.session.query(":SYSTem:ERRor?")
            try:
                code, _ = scpi.parse_error(text)
            except ReplyError as exc:
                raise self.fail(str(exc)) from None
            if code == 0:
                return found
            found.append(text.strip())
        raise self.fail(f"the error queue did not empty after {MAX_ERRORS} reads "
                        f"(last: {found[-1]})")

    def check_errors(self, when: str) -> None:
        """Fail when the error queue holds anything (``when``: after what)."""
        found = self.errors()
        if found:
            more = f" (and {len(found) - 1} more)" if len(found) > 1 else ""
            raise self.fail(f"instrument error after {when}: {found[0]}{more}")

    def configure(self) -> list[str]:
        """Headers off, WORD little-endian, streaming off; checked in the error queue.

        Returns
        -------
        list of str
            What the error queue held before (left by an earlier session), cleared.
        """
        stale = self.errors()
        for command in (":SYSTem:HEADer OFF", ":WAVeform:FORMat WORD",
                        ":WAVeform:BYTeorder LSBFirst", ":WAVeform:STReaming OFF"):
            self.session.write(command)
        self.check_errors("setting up the waveform transfer")
        return stale

    def acquire(self, identity: Identity, channels: tuple[int, ...]) -> Acquisition:
        """Digitize the channels, wait for it, and read each one's preamble and block."""
        sources = [f"CHANnel{n}" for n in channels]
        self.session.write(f":DIGitize {','.join(sources)}")
        done = self.session.query("*OPC?").strip()
        if done.lstrip("+") != "1":
            raise self.fail(f"*OPC? answered {done[:40]!r}, expected 1")
        records = []
        for n, source in zip(channels, sources, strict=True):
            self.session.write(f":WAVeform:SOURce {source}")
            text = self.session.query(":WAVeform:PREamble?")
            try:
                preamble = scpi.parse_preamble(text)
            except ReplyError as exc:
                raise self.fail(f"{source}: {exc}") from None
            codes = self._block(source)
            try:
                scpi.check_block(preamble, codes, source)
            except ReplyError as exc:
                raise self.fail(str(exc)) from None
            records.append(ChannelRecord(n, preamble, codes))
        self.check_errors(f"acquiring {','.join(sources)}")
        return Acquisition(identity, self.resource, tuple(records))

    def _block(self, source: str) -> bytes:
        """The data of the definite-length block ``:WAVeform:DATA?`` answers."""
        command = ":WAVeform:DATA?"
        self.session.write(command)
        header = self.session.read_bytes(2, command)
        try:
            if header[:1] != b"#" or not header[1:2].isdigit():
                scpi.block_length(header, b"")
            digits = self.session.read_bytes(int(header[1:2]), command) \
                if header[1:2] != b"0" else b""
            length = scpi.block_length(header, digits)
        except ReplyError as exc:
            raise self.fail(f"{source}: {command}: {exc}") from None
        data = self.session.read_bytes(length, command) if length else b""
        end = self.session.read_bytes(1, command)
        if end != b"\n":
            raise self.fail(f"{source}: {command}: the block of {length} bytes is followed "
                            f"by {end!r}, not a newline (longer than announced?)")
        return data
