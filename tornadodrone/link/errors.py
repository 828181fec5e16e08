"""The flight's error: a flight that could not start, or ended before the loop could report it."""

from __future__ import annotations

from tornadodrone.errors import ExitCode, TornadoError


class FlightError(TornadoError):
    """A flight that did not fly; :attr:`exit_code` is the outcome (docs/flight.md)."""

    exit_code = ExitCode.CONNECT

    def __init__(self, message: str, exit_code: ExitCode) -> None:
        super().__init__(message, exit_code)
