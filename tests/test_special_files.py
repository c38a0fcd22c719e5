"""Anything but a regular file is refused before it is read: a named pipe without a writer
would block ``open`` forever, a device may never end.

Each read runs in a thread; should it block (the old behaviour), the test opens the pipe
for writing after a few seconds to release it, and fails instead of hanging.
"""

from __future__ import annotations

import os
import socket
import threading
from pathlib import Path

import pytest

from auvtune.errors import ConfigError
from auvtune.files import read_json, read_text, read_toml

pytestmark = pytest.mark.skipif(not hasattr(os, "mkfifo"), reason="no named pipes here")


def _outcome_within(seconds: float, fifo: Path, call) -> object:
    """What ``call()`` returned or raised, failing if it blocked for ``seconds``."""
    result: list[object] = []

    def target():
        try:
            result.append(call())
        except BaseException as exc:  # noqa: BLE001 - handed to the test
            result.append(exc)

    thread = threading.Thread(target=target, daemon=True)
    thread.start()
    thread.join(seconds)
    if thread.is_alive():  # blocked in open(): a writer releases it (it then reads EOF)
        os.close(os.open(fifo, os.O_WRONLY | os.O_NONBLOCK))
        thread.join(seconds)
        pytest.fail(f"reading the named pipe {fifo} blocked")
    return result[0]


@pytest.mark.parametrize("read, what", [(read_toml, "config file"), (read_toml, "batch file"),
                                        (read_toml, "vehicle file"), (read_json, "checkpoint"),
                                        (read_text, "gains table")])
def test_a_named_pipe_is_refused_without_blocking(tmp_path, read, what):
    fifo = tmp_path / "pipe.toml"
    os.mkfifo(fifo)
    outcome = _outcome_within(5.0, fifo, lambda: read(fifo, what))
    assert isinstance(outcome, ConfigError)
    assert str(outcome) == f"{what} {fifo}: is a named pipe (FIFO), expected a regular file"


def test_the_command_line_refuses_a_named_pipe_as_config(run_cli, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    fifo = tmp_path / "c.toml"
    os.mkfifo(fifo)
    code, out, err = _outcome_within(
        5.0, fifo, lambda: run_cli("velocity", "--config", str(fifo), "--out", "out"))
    assert (code, err) == (1, f"error: config file {fifo}: is a named pipe (FIFO), expected a "
                              "regular file\n")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["c.toml"]


def test_a_socket_and_a_device_are_refused(tmp_path):
    path = tmp_path / "s.toml"
    with socket.socket(socket.AF_UNIX) as server:
        server.bind(str(path))
        with pytest.raises(ConfigError, match=r"s\.toml: is a socket, expected a regular file$"):
            read_toml(path, "vehicle file")
    if os.path.exists("/dev/null"):
        with pytest.raises(ConfigError, match="is a character device, expected a regular file"):
            read_toml("/dev/null", "vehicle file")


def test_a_link_to_a_regular_file_is_read(tmp_path):
    (tmp_path / "real.toml").write_text("a = 1\n", encoding="utf-8")
    (tmp_path / "link.toml").symlink_to(tmp_path / "real.toml")
    assert read_toml(tmp_path / "link.toml", "config file") == {"a": 1}
