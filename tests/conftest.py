"""Shared by every test: the daemons keep their journal in the test's own directory (never in
~/.local/state), and a throw-away CA with the secure router of deploy/zenoh/ (`site`) for the
tests that need TLS and access control (they skip where the openssl binary is missing).

Hypothesis runs `repeatable` unless HYPOTHESIS_PROFILE names another: derandomised (each test's
examples follow from its name, so a red run is replayed by running it again), no example
database to carry between runs, and no deadline (a shared or loaded machine is slow, not wrong:
speed is measured by the benchmarks). `HYPOTHESIS_PROFILE=explore` draws new examples each run
and keeps the failing ones in .hypothesis/ (replayed first the next time).
"""

from __future__ import annotations

import json
import os
import subprocess
from dataclasses import dataclass
from pathlib import Path

import pytest
from hypothesis import settings

from lejon_bus.kinematics import clear_per_profile
from lejon_bus.session import BusOptions

settings.register_profile("repeatable", derandomize=True, database=None, deadline=None, print_blob=True)
settings.register_profile("explore", deadline=None, print_blob=True)
settings.load_profile(os.environ.get("HYPOTHESIS_PROFILE", "repeatable"))

DEPLOY = Path(__file__).resolve().parents[1] / "deploy" / "zenoh"


def pytest_terminal_summary(terminalreporter: pytest.TerminalReporter, config: pytest.Config) -> None:
    """The shuffled order's number at the end of every run, `-q` or not (pytest-randomly says it
    only in the header, which `-q` leaves out): `pytest --randomly-seed=N` replays a red run."""
    if config.pluginmanager.has_plugin("randomly"):
        seed = config.getoption("randomly_seed")
        terminalreporter.write_line(f"the tests ran in the order of --randomly-seed={seed} (it replays them)")


@pytest.fixture(autouse=True)
def _per_profile_afresh_under_mutation() -> None:
    """Under `make mutants` each test computes its profiles' derived values itself, so that mutmut
    sees which tests call them (a warm cache would hide the callers; docs/tools/mutants.md)."""
    if os.environ.get("MUTANT_UNDER_TEST"):
        clear_per_profile()


@pytest.fixture(autouse=True)
def _state_dir(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("LEJON_STATE_DIR", str(tmp_path / "lejon-state"))


def openssl(*args: str, cwd: Path) -> None:
    subprocess.run(["openssl", *args], cwd=cwd, check=True, capture_output=True, timeout=30)


@pytest.fixture(scope="module")
def tls(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A throw-away CA and a router certificate for 127.0.0.1 and localhost, signed by it."""
    d = tmp_path_factory.mktemp("tls")
    ec = ("-newkey", "ec", "-pkeyopt", "ec_paramgen_curve:prime256v1", "-nodes")
    openssl(
        "req",
        "-x509",
        *ec,
        "-keyout",
        "ca.key",
        "-out",
        "ca.pem",
        "-days",
        "1",
        "-subj",
        "/CN=test-ca",
        cwd=d,
    )
    openssl("req", *ec, "-keyout", "router.key", "-out", "router.csr", "-subj", "/CN=localhost", cwd=d)
    (d / "ext.cnf").write_text(
        "subjectAltName=IP:127.0.0.1,DNS:localhost\nbasicConstraints=CA:FALSE\nextendedKeyUsage=serverAuth\n"
    )
    openssl("x509", "-req", "-in", "router.csr", "-CA", "ca.pem", "-CAkey", "ca.key", "-CAcreateserial",
            "-out", "router.pem", "-days", "1", "-extfile", "ext.cnf", cwd=d)  # fmt: skip
    return d


@dataclass(frozen=True)
class Site:
    router: BusOptions
    endpoint: str
    """tls/127.0.0.1:PORT"""
    tls: Path
    tmp: Path

    def client(
        self, user: str = "operator", password: str = "change-me-operator", **changes: str
    ) -> BusOptions:
        """deploy/zenoh/client-tls.json5 with this site's endpoint, CA and the given user."""
        text = (DEPLOY / "client-tls.json5").read_text()
        text = text.replace("tls/127.0.0.1:7447", changes.get("endpoint", self.endpoint))
        text = text.replace("/etc/lejon/tls/ca.pem", changes.get("ca", str(self.tls / "ca.pem")))
        path = self.tmp / f"client-{user}-{len(list(self.tmp.iterdir()))}.json5"
        path.write_text(text)
        auth = json.dumps({"user": user, "password": password})
        return BusOptions.for_client(config_file=path, extra={"transport/auth/usrpwd": auth})


@pytest.fixture
def site(tls: Path, tmp_path: Path, endpoint: str) -> Site:
    """deploy/zenoh/router-acl.json5 on a free loopback port, with the test's certificates."""
    tls_endpoint = endpoint.replace("tcp/", "tls/")
    users = tmp_path / "users.txt"
    users.write_text((DEPLOY / "users.example.txt").read_text())
    text = (DEPLOY / "router-acl.json5").read_text()
    for old, new in (
        ("/etc/lejon/zenoh-users.txt", str(users)),
        ("tls/0.0.0.0:7447", tls_endpoint),
        ("/etc/lejon/tls/router.pem", str(tls / "router.pem")),
        ("/etc/lejon/tls/router.key", str(tls / "router.key")),
    ):
        assert old in text, old
        text = text.replace(old, new)
    path = tmp_path / "router-acl.json5"
    path.write_text(text)
    return Site(BusOptions.for_daemon(config_file=path), tls_endpoint, tls, tmp_path)
