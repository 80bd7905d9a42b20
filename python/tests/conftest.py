"""Shared fixtures: the repository, the release binary, a running service."""

from __future__ import annotations

import os
import pathlib
import re
import subprocess
import time

import pytest

ROOT = pathlib.Path(__file__).resolve().parents[2]


def binary() -> pathlib.Path:
    """The skycover binary: $SKYCOVER_BIN, else the release build of this checkout."""
    p = pathlib.Path(os.environ.get("SKYCOVER_BIN", ROOT / "target" / "release" / "skycover"))
    if not p.is_file():
        pytest.skip(f"no skycover binary at {p}: run `cargo build --release` first")
    return p


@pytest.fixture(scope="session")
def skycover_bin() -> pathlib.Path:
    return binary()


class Service:
    """`skycover serve` on a free loopback port, stopped at the end."""

    def __init__(self, *args: str) -> None:
        self.proc = subprocess.Popen(
            [str(binary()), "serve", "--addr", "127.0.0.1:0", *args],
            stdout=subprocess.PIPE,
            stderr=subprocess.STDOUT,
            text=True,
        )
        line = self.proc.stdout.readline()
        m = re.search(r"http://[0-9.]+:[0-9]+", line)
        if not m:
            self.proc.kill()
            raise RuntimeError(f"the service did not say where it listens: {line!r}")
        self.url = m.group(0)
        from skycover.client import Client

        self.client = Client(self.url)
        deadline = time.monotonic() + 30
        while not self.client.ready():
            if time.monotonic() > deadline or self.proc.poll() is not None:
                self.stop()
                raise RuntimeError("the service did not become ready")
            time.sleep(0.05)

    def stop(self) -> None:
        self.proc.terminate()
        try:
            self.proc.wait(timeout=10)
        except subprocess.TimeoutExpired:
            self.proc.kill()


@pytest.fixture
def service_factory():
    started: list[Service] = []

    def start(*args: str) -> Service:
        s = Service(*args)
        started.append(s)
        return s

    yield start
    for s in started:
        s.stop()
