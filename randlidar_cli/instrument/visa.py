"""The connection to an instrument: PyVISA with the pure-Python ``pyvisa-py`` backend.

:func:`open_session` opens a VISA resource (``TCPIP0::host::5025::SOCKET``, or
``TCPIP0::host::inst0::INSTR`` for VXI-11) and gives a :class:`Session` whose every
failure is an :class:`~randlidar_cli.instrument.scpi.InstrumentError` naming the
resource and the command it happened in: no answer within the timeout, a connection
refused or lost.  Nothing here knows SCPI; :mod:`randlidar_cli.instrument.infiniium`
does.
"""

from __future__ import annotations

from randlidar_cli.instrument.scpi import InstrumentError

#: What to ``pip install`` for ``randlidar acquire``.
EXTRA = "pip install 'randlidar[acquire]'"


class MissingPyvisa(InstrumentError):
    """PyVISA or pyvisa-py is not installed (the ``acquire`` extra): exit 2."""

    exit_code = 2


class Session:
    """Lines and bytes to and from one instrument, with one timeout for every reply.

    Parameters
    ----------
    resource : str
        The VISA resource name (named in every error).
    inst : pyvisa.resources.MessageBasedResource
        The open resource.
    timeout : float, s
        How long any one reply may take.
    """

    def __init__(self, resource: str, inst, timeout: float) -> None:
        self.resource, self.inst, self.timeout = resource, inst, timeout
        inst.timeout = timeout * 1e3  # ms
        inst.write_termination = "\n"
        inst.read_termination = "\n"
        try:  # pyvisa-py's socket reads 4 KiB a call: a block of 8 MB in 1 MiB calls is
            # 1.6x faster (0.35 s -> 0.22 s from the emulator on 127.0.0.1)
            inst.visalib.sessions[inst.session].max_recv_size = 1 << 20
        except (AttributeError, KeyError, TypeError):
            pass

    def fail(self, message: str) -> InstrumentError:
        return InstrumentError(self.resource, message)

    def _lost(self, command: str, exc: Exception) -> InstrumentError:
        import pyvisa

        if isinstance(exc, pyvisa.errors.VisaIOError) and \
                exc.error_code == pyvisa.constants.StatusCode.error_timeout:
            if self._closed_by_peer():
                return self.fail(f"connection closed by the instrument during {command}")
            return self.fail(f"no answer to {command} within {self.timeout:g} s "
                             "(timeout=)")
        text = " ".join(str(exc).split()) or type(exc).__name__
        if isinstance(exc, ConnectionRefusedError):
            return self.fail(f"cannot connect ({text[:120]})")
        return self.fail(f"connection lost during {command} ({text[:120]})")

    def _closed_by_peer(self) -> bool:
        """True when the socket under a pyvisa-py TCPIP SOCKET session reads end-of-file."""
        import socket

        try:
            sock = self.inst.visalib.sessions[self.inst.session].interface
            return sock.recv(1, socket.MSG_PEEK | socket.MSG_DONTWAIT) == b""
        except Exception:  # noqa: BLE001 - another backend or resource kind: cannot tell
            return False

    def write(self, command: str) -> None:
        """Send one command line."""
        try:
            self.inst.write(command)
        except Exception as exc:  # noqa: BLE001 - pyvisa's errors and the socket's
            raise self._lost(command, exc) from None

    def query(self, command: str) -> str:
        """Send a query and return its one-line answer (without the newline)."""
        self.write(command)
        try:
            return self.inst.read()
        except UnicodeDecodeError:
            raise self.fail(f"{command} answered bytes that are not text") from None
        except Exception as exc:  # noqa: BLE001
            raise self._lost(command, exc) from None

    def read_bytes(self, count: int, command: str) -> bytes:
        """Exactly ``count`` bytes of the answer to ``command`` (binary: no line ends).

        Raises
        ------
        InstrumentError
            Fewer bytes arrived within the timeout (named with how many did).
        """
        termination = self.inst.read_termination
        self.inst.read_termination = None  # a block's bytes may hold newlines
        try:
            data = self.inst.read_bytes(count)
        except Exception as exc:  # noqa: BLE001
            error = self._lost(command, exc)
            raise self.fail(f"{error.reason}: fewer than the {count} bytes announced "
                            "arrived") from None
        finally:
            self.inst.read_termination = termination
        if len(data) != count:
            raise self.fail(f"{command}: {len(data)} of the {count} bytes announced arrived")
        return data

    def close(self) -> None:
        try:
            self.inst.close()
        except Exception:  # noqa: BLE001 - closing a lost connection
            pass


def open_session(resource: str, timeout: float) -> Session:
    """Open ``resource`` with pyvisa-py (``@py``).

    Raises
    ------
    InstrumentError
        The resource name is not valid, or the instrument cannot be reached.
    MissingPyvisa
        PyVISA or pyvisa-py is not installed.
    """
    try:
        import pyvisa
        import pyvisa_py  # noqa: F401 - the backend '@py' names
    except ImportError:
        raise MissingPyvisa(resource, f"acquire needs PyVISA and pyvisa-py: {EXTRA}"
                            ) from None
    manager = pyvisa.ResourceManager("@py")
    try:
        inst = manager.open_resource(resource, open_timeout=int(timeout * 1e3))
    except Exception as exc:  # noqa: BLE001 - refused, unknown host, bad name
        text = " ".join(str(exc).split()) or type(exc).__name__
        raise InstrumentError(resource, f"cannot connect ({text[:160]})") from None
    return Session(resource, inst, timeout)
