"""`rvlab eval --engine ray --address ADDR` where no Ray cluster answers: one line naming the address and what
to check, at once (a TCP probe before ray.init, whose own connect retries for minutes), exit non-zero, no
evaluation directory left behind; auto / local / no address are left to Ray as before, and an address that
answers passes the probe."""

from __future__ import annotations

import os
import socket

import pytest

from rvlab.runs import ray_engine
from rvlab.runs.ray_engine import EngineUnavailable, check_address


class _RayThatMustNotBeCalled:
    """Stands in for the ray module: the probe must stop before ray.init (which would retry for minutes)."""

    def __init__(self) -> None:
        self.init_calls: list[str | None] = []

    def is_initialized(self) -> bool:
        return False

    def init(self, address=None, **_: object) -> None:
        self.init_calls.append(address)


@pytest.fixture
def closed_port() -> int:
    """A local TCP port that was free a moment ago and that nothing listens on now."""
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as sock:
        sock.bind(("127.0.0.1", 0))
        return sock.getsockname()[1]


@pytest.fixture(autouse=True)
def no_ray_address(monkeypatch):
    monkeypatch.delenv("RAY_ADDRESS", raising=False)


def _refused(address: str) -> str:
    ray = _RayThatMustNotBeCalled()
    with pytest.raises(EngineUnavailable) as info:
        ray_engine._connect(ray, address)
    assert ray.init_calls == []
    message = str(info.value)
    assert "\n" not in message and f"the Ray cluster at {address}:" in message
    assert "ray start --head" in message
    return message


def test_a_closed_gcs_port_is_refused_before_ray_init(closed_port):
    message = _refused(f"127.0.0.1:{closed_port}")
    assert "connection refused" in message and f"port {closed_port} is its GCS port (6379" in message


def test_a_closed_ray_client_port_is_refused_before_ray_init(closed_port):
    message = _refused(f"ray://127.0.0.1:{closed_port}")
    assert "connection refused" in message and f"port {closed_port} is its Ray Client port (10001" in message


def test_a_host_name_that_does_not_resolve_is_refused_before_ray_init():
    message = _refused("no-such-host.invalid:6379")
    assert "the host name no-such-host.invalid does not resolve" in message


def test_addresses_read_as_host_port_or_ray_client_the_rest_left_to_ray():
    assert ray_engine._split_address("ray://head.example") == ("head.example", 10001, True)
    assert ray_engine._split_address("head.example:6380") == ("head.example", 6380, False)
    assert ray_engine._split_address("[::1]:6379") == ("::1", 6379, False)
    for left_to_ray in ("auto", "local", "", "head.example", "head:port", "anyscale://x", "a:b:c"):
        assert ray_engine._split_address(left_to_ray) is None, left_to_ray


def test_auto_local_and_no_address_are_left_to_ray(monkeypatch, closed_port):
    for address in ("", "auto", "local"):
        check_address(address)  # nothing to probe: Ray finds or starts the instance
    monkeypatch.setenv("RAY_ADDRESS", f"127.0.0.1:{closed_port}")  # what ray.init uses for "" and auto
    for address in ("", "auto"):
        with pytest.raises(EngineUnavailable, match=f"at 127.0.0.1:{closed_port} \\(from RAY_ADDRESS\\)"):
            check_address(address)
    check_address("local")


def test_an_address_that_accepts_a_connection_passes():
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as server:
        server.bind(("127.0.0.1", 0))
        server.listen()
        port = server.getsockname()[1]
        check_address(f"127.0.0.1:{port}")
        check_address(f"ray://localhost:{port}")


def test_the_cli_says_one_line_naming_the_address_and_exits_non_zero(tmp_path, capsys, monkeypatch, closed_port):
    ray = pytest.importorskip("ray")
    from rvlab.cli import main

    if ray.is_initialized():  # the engine would use that instance and never look at --address
        pytest.skip("a Ray instance is already running in this process")

    for name in [n for n in os.environ if n.startswith("RVLAB_")]:
        monkeypatch.delenv(name)
    address, out = f"127.0.0.1:{closed_port}", tmp_path / "eval"
    code = main(["--home", str(tmp_path / "home"), "eval", "--engine", "ray", "--address", address, "--runs", "1",
                 "--tasks", "1", "--llm", "scripted", "--out", str(out)])
    captured = capsys.readouterr()
    assert code != 0 and captured.out == ""
    naming = [line for line in captured.err.splitlines() if address in line]
    assert len(naming) == 1 and naming[0].startswith(f"rvlab: error: --engine ray: cannot reach the Ray cluster "
                                                     f"at {address}: "), captured.err
    assert "Traceback" not in captured.err
    assert not out.exists()  # nothing ran: the evaluation directory is not started


MALFORMED = ("BADADDRESS", "head.example", "head:port", "head:99999", "head:0", "a:b:c", "ray://head:port",
             "ray://", "http://head:8265", "no_such_module_xyz://head")


@pytest.mark.parametrize("address", MALFORMED)
def test_a_malformed_address_is_a_usage_problem_naming_the_forms(address):
    problem = ray_engine.address_problem(address)
    assert problem == f"--address: {address!r} is not a Ray address; give {ray_engine.ADDRESS_FORMS}"
    assert "\n" not in problem
    for form in ("HOST:PORT", "ray://HOST[:PORT]", "auto", "local"):
        assert form in ray_engine.ADDRESS_FORMS


@pytest.mark.parametrize("address", ["", "auto", "local", "head.example:6379", "10.0.0.2:6380", "[::1]:6379",
                                     "ray://head.example", "ray://head.example:10001", "json://x"])
def test_well_formed_addresses_and_those_ray_takes_itself_pass(address):
    assert ray_engine.address_problem(address) is None  # json:// stands for an installed module's scheme


def test_a_malformed_ray_address_variable_is_named_for_an_empty_or_auto_address(monkeypatch):
    monkeypatch.setenv("RAY_ADDRESS", "BADADDRESS")
    for address in ("", "auto"):
        problem = ray_engine.address_problem(address, "eval.ray_address")
        assert problem is not None and problem.startswith(
            "eval.ray_address: RAY_ADDRESS='BADADDRESS' (which Ray uses for an empty or auto eval.ray_address) "
            "is not a Ray address; give HOST:PORT"), problem
    assert ray_engine.address_problem("local") is None  # Ray does not read RAY_ADDRESS for local
    assert ray_engine.address_problem("head.example:6379") is None


def _ray_must_not_be_touched(monkeypatch) -> None:
    def refuse(*_: object, **__: object) -> None:
        raise AssertionError("a malformed address must be refused before Ray is imported or joined")

    monkeypatch.setattr(ray_engine, "import_ray", refuse)
    monkeypatch.setattr(ray_engine, "_connect", refuse)


@pytest.mark.parametrize("where", ["flag", "setting"])
def test_the_cli_refuses_a_malformed_address_with_exit_2_and_one_line(where, tmp_path, capsys, monkeypatch):
    """Without Ray: the check comes before Ray is imported, so it holds whether or not the extra is installed."""
    from rvlab.cli import main

    for name in [n for n in os.environ if n.startswith("RVLAB_")]:
        monkeypatch.delenv(name)
    _ray_must_not_be_touched(monkeypatch)
    out = tmp_path / "eval"
    argv = ["--home", str(tmp_path / "home"), "eval", "--engine", "ray", "--runs", "1", "--llm", "scripted",
            "--out", str(out)]
    if where == "flag":
        argv += ["--address", "BADADDRESS"]
        named = "--address"
    else:
        monkeypatch.setenv("RVLAB_EVAL__RAY_ADDRESS", "BADADDRESS")
        named = "eval.ray_address"
    assert main(argv) == 2
    captured = capsys.readouterr()
    assert captured.out == ""
    assert captured.err == (f"rvlab: error: {named}: 'BADADDRESS' is not a Ray address; give "
                            f"{ray_engine.ADDRESS_FORMS}\n")
    assert not out.exists()
