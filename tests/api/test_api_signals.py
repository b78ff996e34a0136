"""Signals: the library installs no handler (the command line does, cli_interrupts.py), and a campaign's
flight process honours `interrupt` even when started with SIGINT ignored (a background job)."""

from __future__ import annotations

import signal

import vtol_cosim
from vtol_cosim.campaign.host import FlightHost


def test_a_run_of_the_library_leaves_the_signal_handlers_alone(ring):
    before = {s: signal.getsignal(s) for s in (signal.SIGINT, signal.SIGTERM)}
    during: list[dict] = []
    observe = lambda t: during.append({s: signal.getsignal(s) for s in before})  # noqa: E731
    vtol_cosim.run(ring, stop=0.2, observers=[observe])
    assert len(during) == 21 and all(handlers == before for handlers in during)


def test_the_flight_process_honours_sigint_even_when_started_with_it_ignored():
    """Started while SIGINT is ignored, the child inherits SIG_IGN; before the fix it kept it, and
    `interrupt` during a flight waited for the flight to end (tests/campaign/test_host.py: DID NOT RAISE)."""
    previous = signal.signal(signal.SIGINT, signal.SIG_IGN)
    host = FlightHost()
    try:
        assert host.call(signal.getsignal, signal.SIGINT) is signal.default_int_handler
    finally:
        signal.signal(signal.SIGINT, previous)
        host.close()
