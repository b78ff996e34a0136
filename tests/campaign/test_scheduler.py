"""`--scheduler` where no Dask scheduler answers: one line naming the address, exit code 2, no
traceback (none from a half-made Client's `__del__` either), whatever listens there or does not.
The fake servers listen on 127.0.0.1 only."""

from __future__ import annotations

import socket
import subprocess
import sys
import threading
from collections.abc import Iterator
from contextlib import contextmanager

import pytest
from vtol_cosim.campaign.runner import DaskCluster
from vtol_cosim.errors import EXIT_BAD_INPUT, ConfigurationError


@contextmanager
def fake_server(reply: bytes | None) -> Iterator[int]:
    """A TCP server on 127.0.0.1 that sends `reply` to every connection (None: says nothing)."""
    listener = socket.create_server(("127.0.0.1", 0))
    accepted: list[socket.socket] = []

    def serve() -> None:
        while True:
            try:
                connection, _ = listener.accept()
            except OSError:
                return
            accepted.append(connection)
            if reply is not None:
                connection.sendall(reply)

    thread = threading.Thread(target=serve, daemon=True)
    thread.start()
    try:
        yield listener.getsockname()[1]
    finally:
        listener.close()
        for connection in accepted:
            connection.close()


def free_port() -> int:
    with socket.create_server(("127.0.0.1", 0)) as probe:
        return probe.getsockname()[1]


HTTP = b"HTTP/1.1 400 Bad Request\r\nContent-Length: 0\r\n\r\n" * 4


@pytest.mark.parametrize(
    "reply, expected",
    [
        (HTTP, "something listens there, but it does not answer as a Dask scheduler"),
        (None, "no Dask scheduler answered within 1 s"),
    ],
    ids=["another-protocol", "silent"],
)
def test_something_that_is_not_a_scheduler_is_one_line(reply, expected):
    with fake_server(reply) as port, pytest.raises(ConfigurationError) as error:
        DaskCluster(f"tcp://127.0.0.1:{port}", timeout=1.0)
    assert str(error.value) == f"--scheduler tcp://127.0.0.1:{port}: {expected}"


def test_a_port_where_nothing_listens_is_one_line():
    port = free_port()
    with pytest.raises(ConfigurationError) as error:
        DaskCluster(f"tcp://127.0.0.1:{port}", timeout=1.0)
    message = str(error.value)
    assert message.startswith(f"--scheduler tcp://127.0.0.1:{port}: cannot connect:") and "\n" not in message


def test_the_command_says_one_line_and_exits_2(scenario_archive, tmp_path):
    with fake_server(HTTP) as port:
        command = [
            sys.executable,
            "-m",
            "vtol_cosim.cli",
            "campaign",
            str(scenario_archive("simultaneous")),
            "--runs",
            "1",
            "--scheduler",
            f"tcp://127.0.0.1:{port}",
            "--out",
            str(tmp_path / "c"),
        ]
        result = subprocess.run(command, capture_output=True, text=True, timeout=120)
    assert result.returncode == EXIT_BAD_INPUT
    assert result.stderr.splitlines() == [
        f"vtol-cosim: error: --scheduler tcp://127.0.0.1:{port}: something listens there, "
        "but it does not answer as a Dask scheduler"
    ]
