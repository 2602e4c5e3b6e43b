"""Byte-level emulators of real device protocols, reachable in process (`emu://name`) or over a pty."""
