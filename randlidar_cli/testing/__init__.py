"""Stand-ins for hardware, for the tests and for trying the lab loop without a scope
(:mod:`~randlidar_cli.testing.scope_emulator`: a Keysight Infiniium over TCP)."""
