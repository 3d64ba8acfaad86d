"""A Keysight Infiniium emulator: the SCPI of ``randlidar acquire`` over TCP on 127.0.0.1.

Written apart from :mod:`randlidar_cli.instrument` (it shares no code with the client),
so that the tests compare what the client made of the answers with what this emulator
meant: it knows the volts of every channel of every acquisition (:meth:`Emulator.volts`)
and builds the WORD codes from them with its own scale.  It understands the long and
short forms of the commands ``acquire`` sends, keeps an error queue (an unknown command
adds ``-113,"Undefined header"`` to it, as a scope does) and logs every command line.

Fault modes (:attr:`Emulator.fault`) make it misbehave the ways a real link can:
``slow`` (every answer after :attr:`Emulator.delay` seconds), ``silent`` (``*OPC?`` never
answered), ``drop`` (the connection closed half-way through a block), ``short`` (a
block shorter than its header says), ``long`` (longer), ``malformed`` (a block without
``#``), ``mismatch`` (a whole block of one point fewer than the preamble says),
``preamble`` (a preamble of 23 fields) and ``error`` (an error queued by ``:DIGitize``).

The default signals are a random-LiDAR pair: channel 1 a band-limited random intensity
(the reference), channel 2 the same delayed by :attr:`Emulator.delay_s` (a target at
``c * delay / 2``), plus noise.  Run it by hand for the loop of ``docs/lab.md``::

    python -m randlidar_cli.testing.scope_emulator --port 5025
"""

from __future__ import annotations

import socket
import socketserver
import threading
import time

import numpy as np

#: The commands understood, in their documented long form (short form: the capitals).
COMMANDS = ("*IDN?", ":SYSTem:HEADer", ":WAVeform:FORMat", ":WAVeform:BYTeorder",
            ":WAVeform:STReaming", ":DIGitize", "*OPC?", ":WAVeform:SOURce",
            ":WAVeform:PREamble?", ":WAVeform:DATA?", ":SYSTem:ERRor?")
FAULTS = ("slow", "silent", "drop", "short", "long", "malformed", "mismatch", "preamble",
          "error")


def _node_matches(typed: str, documented: str) -> bool:
    short = "".join(c for c in documented if c.isupper() or c in "*?")
    return typed.upper() in (documented.upper(), short.upper())


def canonical(header: str) -> str | None:
    """The documented long form of a typed command header (``:WAV:PRE?``), or None."""
    typed = header.strip().lstrip(":").split(":")
    for command in COMMANDS:
        nodes = command.lstrip(":").split(":")
        if len(nodes) == len(typed) and all(_node_matches(t, d)
                                            for t, d in zip(typed, nodes, strict=True)):
            return command
    return None


class Emulator:
    """The instrument's state, shared by its connections.

    Attributes
    ----------
    points : int
        Points of every channel's record.
    dt, t0 : float, s
        Sample interval and time of the first sample.
    fault : str or None
        One of :data:`FAULTS`, or None.
    """

    model, serial = "UXR0334A", "MY00000001"
    x_reference = 100  # the preamble's x reference (points): x origin is its time

    def __init__(self, points: int = 20_000, dt: float = 1 / 128e9, t0: float = -50e-9,
                 delay_s: float = 2.001e-9, seed: int = 7) -> None:
        self.points, self.dt, self.t0, self.delay_s, self.seed = points, dt, t0, delay_s, seed
        self.fault: str | None = None
        self.delay = 3.0
        self.log: list[str] = []
        self.errors: list[str] = []
        self.acquisitions = 0  # completed :DIGitize commands
        self.lock = threading.Lock()

    # ---------------------------------------------------------------- the signals
    def volts(self, acquisition: int, channel: int) -> np.ndarray:
        """The volts (float64) of ``channel`` in acquisition ``acquisition`` (from 1)."""
        rng = np.random.default_rng([self.seed, acquisition])
        lag = int(round(self.delay_s / self.dt))
        n = self.points + lag + 64
        white = rng.standard_normal(n)
        spectrum = np.fft.rfft(white)
        spectrum[int(len(spectrum) * 0.02):] = 0  # ~1.3 GHz of 64 GHz: a detector's band
        intensity = np.fft.irfft(spectrum, n)
        intensity = 0.05 + 0.02 * intensity / intensity.std()
        reference = intensity[lag:lag + self.points]
        signal = 0.5 * intensity[:self.points] + 0.002 * rng.standard_normal(self.points)
        traces = {1: reference, 2: signal}
        if channel in traces:
            return traces[channel]
        return 0.001 * channel + 0.01 * rng.standard_normal(self.points)

    def scale(self, channel: int) -> tuple[float, float, int]:
        """``(y increment, y origin, y reference)`` of a channel: its range in 60,000 codes."""
        return 0.16 / 60_000 * channel, 0.05 * channel, 1000 * channel

    def codes(self, acquisition: int, channel: int) -> np.ndarray:
        """The int16 codes the emulator sends for those volts."""
        inc, origin, ref = self.scale(channel)
        return np.round((self.volts(acquisition, channel) - origin) / inc + ref
                        ).astype(np.int16)

    def preamble(self, channel: int) -> str:
        """The 24-field preamble of ``channel`` (the WORD format, 2)."""
        inc, origin, ref = self.scale(channel)
        span = self.points * self.dt
        x_origin = self.t0 + self.x_reference * self.dt  # the time at x reference
        fields = [2, 1, self.points, 0, repr(self.dt), repr(x_origin), self.x_reference,
                  repr(inc), repr(origin), ref, 1, repr(span), repr(self.t0),
                  repr(inc * 65536), repr(origin), '"22 DEC 2026"', '"08:10:11:00"',
                  f'"{self.model}:{self.serial}"', 0, 100, 2, 1, 3.3e10, 0]
        return ",".join(str(f) for f in fields)


class _Connection(socketserver.StreamRequestHandler):
    """One client: command lines in, answers out."""

    def handle(self) -> None:
        emulator: Emulator = self.server.emulator
        source = 1
        for raw in self.rfile:
            line = raw.decode("latin-1").strip()
            if not line:
                continue
            with emulator.lock:
                emulator.log.append(line)
            header, _, argument = line.partition(" ")
            command = canonical(header)
            if command is None:
                emulator.errors.append('-113,"Undefined header"')
                continue
            if command == ":WAVeform:SOURce":
                source = int(argument.strip().upper().lstrip("CHANEL"))
            elif command == ":DIGitize":
                emulator.acquisitions += 1
                if emulator.fault == "error":
                    emulator.errors.append('-222,"Data out of range"')
            elif command.endswith("?"):
                if not self._answer(emulator, command, source):
                    return

    def _answer(self, emulator: Emulator, command: str, source: int) -> bool:
        """Send the answer to a query; False when the connection is to be dropped."""
        if emulator.fault == "slow":
            time.sleep(emulator.delay)
        if command == "*OPC?" and emulator.fault == "silent":
            return True
        if command == "*IDN?":
            reply = f"KEYSIGHT TECHNOLOGIES,{emulator.model},{emulator.serial},11.10.00101"
        elif command == "*OPC?":
            reply = "1"
        elif command == ":SYSTem:ERRor?":
            reply = emulator.errors.pop(0) if emulator.errors else '0,"No error"'
        elif command == ":WAVeform:PREamble?":
            reply = emulator.preamble(source)
            if emulator.fault == "preamble":
                reply = reply.rsplit(",", 1)[0]
        else:
            return self._block(emulator, source)
        self.wfile.write(reply.encode("latin-1") + b"\n")
        return True

    def _block(self, emulator: Emulator, source: int) -> bool:
        codes = emulator.codes(emulator.acquisitions, source)
        if emulator.fault == "mismatch":
            codes = codes[:-1]
        data = codes.astype("<i2").tobytes()
        length = str(len(data)).encode()
        header = b"#" + str(len(length)).encode() + length
        fault = emulator.fault
        if fault == "malformed":
            self.wfile.write(b"1,2,3,4\n")
        elif fault == "drop":
            self.wfile.write(header + data[:len(data) // 2])
            self.wfile.flush()
            self.request.shutdown(socket.SHUT_RDWR)
            return False
        elif fault == "short":
            self.wfile.write(header + data[:-10] + b"\n")
        elif fault == "long":
            self.wfile.write(header + data + b"\x00\x01\n")
        else:
            self.wfile.write(header + data + b"\n")
        return True


class _Server(socketserver.ThreadingTCPServer):
    daemon_threads = True
    allow_reuse_address = True

    def handle_error(self, request, client_address) -> None:
        """A client that went away (it timed out) is no error of the emulator's."""
        import sys

        if not isinstance(sys.exc_info()[1], OSError):
            super().handle_error(request, client_address)


class Running:
    """An emulator serving on 127.0.0.1 in a thread (a context manager).

    Attributes
    ----------
    emulator : Emulator
        Its state (set :attr:`Emulator.fault` to misbehave).
    resource : str
        The VISA resource name that reaches it.
    """

    def __init__(self, emulator: Emulator | None = None, port: int = 0) -> None:
        self.emulator = emulator or Emulator()
        self.server = _Server(("127.0.0.1", port), _Connection)
        self.server.emulator = self.emulator
        self.port = self.server.server_address[1]
        self.resource = f"TCPIP0::127.0.0.1::{self.port}::SOCKET"
        self.thread = threading.Thread(target=self.server.serve_forever,
                                       kwargs={"poll_interval": 0.05}, daemon=True)

    def __enter__(self) -> Running:
        self.thread.start()
        return self

    def __exit__(self, *exc) -> None:
        self.server.shutdown()
        self.server.server_close()


def main(argv: list[str] | None = None) -> None:
    """Serve until Ctrl-C: ``python -m randlidar_cli.testing.scope_emulator``."""
    import argparse

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--port", type=int, default=5025)
    parser.add_argument("--points", type=int, default=20_000)
    parser.add_argument("--fault", choices=FAULTS)
    args = parser.parse_args(argv)
    with Running(Emulator(points=args.points), args.port) as running:
        running.emulator.fault = args.fault
        print(f"emulating a {Emulator.model} at {running.resource} (Ctrl-C ends)",
              flush=True)
        try:
            running.thread.join()
        except KeyboardInterrupt:
            pass


if __name__ == "__main__":
    main()
