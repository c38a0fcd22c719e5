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


def _batch_recording(tmp_path: Path, vehicle: str) -> Path:
    """A batch folder whose batch.json records a run 'kept' on ``vehicle``, without its
    input hash (so a resume hashes the file), and a batch file that no longer lists it."""
    import json

    from auvtune.settings import RunSettings

    (tmp_path / "b.toml").write_text('[[run]]\nname = "a"\nloop = "velocity"\n',
                                     encoding="utf-8")
    out = tmp_path / "out"
    out.mkdir()
    run = {"name": "kept", "disturbance": "none",
           "settings": RunSettings(loop="velocity", vehicle=vehicle).dump()}
    (out / "batch.json").write_text(json.dumps({"runs": [run], "inputs": {}}),
                                    encoding="utf-8")
    (out / ".auvtune").write_text('{"auvtune": "0", "kind": "batch"}', encoding="utf-8")
    return out


def _files(root: Path) -> list[tuple[str, int]]:
    return sorted((str(p.relative_to(root)), p.lstat().st_size) for p in root.rglob("*"))


def test_batch_resume_hashes_a_recorded_vehicle_through_the_guard(run_cli, tmp_path,
                                                                  monkeypatch):
    # batch --resume --force hashed a recorded run's vehicle with read_bytes():
    # a named pipe there hung forever
    monkeypatch.chdir(tmp_path)
    fifo = tmp_path / "v.toml"
    os.mkfifo(fifo)
    _batch_recording(tmp_path, str(fifo))
    before = _files(tmp_path)
    code, out, err = _outcome_within(
        5.0, fifo, lambda: run_cli("batch", "b.toml", "--out", "out", "--resume", "--force"))
    assert (code, err) == (1, f"error: vehicle file {fifo}: is a named pipe (FIFO), expected a "
                              "regular file\n")
    assert _files(tmp_path) == before


@pytest.mark.skipif(not os.path.exists("/dev/zero"), reason="no /dev/zero on this system")
def test_batch_resume_refuses_a_recorded_dev_zero(run_cli, tmp_path, monkeypatch):
    # ... and /dev/zero filled the memory
    monkeypatch.chdir(tmp_path)
    _batch_recording(tmp_path, "/dev/zero")
    before = _files(tmp_path)
    code, _, err = run_cli("batch", "b.toml", "--out", "out", "--resume", "--force")
    assert (code, err) == (1, "error: vehicle file /dev/zero: is a character device, expected a "
                              "regular file\n")
    assert _files(tmp_path) == before


def test_input_hashing_is_bounded_like_every_read(tmp_path):
    from auvtune.limits import MAX_TEXT_FILE_BYTES
    from auvtune.runs.execute import input_digest
    from auvtune.settings import RunSettings

    big = tmp_path / "big.toml"
    big.write_bytes(b"#" * (MAX_TEXT_FILE_BYTES + 1))
    with pytest.raises(ConfigError, match=r"big\.toml: larger than the limit of 1 MiB"):
        input_digest(RunSettings(loop="velocity", vehicle=str(big)))
