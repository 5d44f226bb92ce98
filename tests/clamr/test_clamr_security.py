"""clamr's link security over real loopback sockets: TLS, mutual TLS, AUTHENTICATE, and the per-peer limits.

Certificates are made for the session by ``openssl`` in a temporary folder
(:mod:`tls_certs`); nothing secret is committed.
"""

from __future__ import annotations

import asyncio
import ssl
from collections.abc import Coroutine
from pathlib import Path
from typing import Any, TypeVar

import pytest
from tls_certs import Pki

import clamr
from clamr import ClamrTimeout, ConnectionClosed, CredentialsError, Message, SlowPeer, Unauthorized
from clamr.aio import ClamrClient, ClamrStream, serve
from clamr.aio.auth import admit, authenticate
from clamr.aio.tls import client_context, server_context, tls_failure
from clamr.auth import (
    TokenTable,
    certificate_names,
    load_own_token,
    loose_permissions,
    own_token,
    presented_credentials,
    request_authenticate,
)

T = TypeVar("T")
TOKEN = "s3cret-robot1-token"


def run(coro: Coroutine[Any, Any, T]) -> T:
    async def bounded() -> T:
        return await asyncio.wait_for(coro, 30.0)

    return asyncio.run(bounded())


async def echo_status(stream: ClamrStream) -> None:
    async for event in stream:
        if isinstance(event, Message) and event.id is not None:
            tls = "yes" if stream.writer.get_extra_info("cipher") is not None else "no"
            await stream.send(clamr.inform_status(event, {"tls": tls}, id=f"ws-{event.id}"))


# ------------------------------------------------------------------ tokens, pure


def test_a_tokens_file_is_read_with_comments_and_checked() -> None:
    table = TokenTable.parse("# robots of bay 2\nrobot1  tok-1 # the forklift\n\nRobot2 tok-2\n", "tokens")
    assert len(table) == 2 and "robot2" in table and table.token_for("ROBOT1") == "tok-1"
    assert table.check("robot1", "tok-1") and table.check("ROBOT2", "tok-2")
    assert not table.check("robot1", "tok-2") and not table.check("robot1", "tok-1x")
    assert not table.check("robot9", "tok-1") and not table.check("robot1", "")


@pytest.mark.parametrize(("text", "message"), [
    ("robot1\n", r"tokens:1: expected 'ROBOT-ID TOKEN', found 1 fields"),
    ("robot1 a b\n", r"tokens:1: expected 'ROBOT-ID TOKEN', found 3 fields"),
    ("\nrobot1 a\nrobot1 b\n", r"tokens:3: expected each robot once, found robot1 again"),
    ("cl-user::x tok\n", r"tokens:1: expected a robot id such as robot1, found 'cl-user::x'"),
    ('robot1 "quoted"\n', r"tokens:1: expected a token of printable ASCII without quotes"),
])
def test_a_bad_tokens_file_names_the_line(text: str, message: str) -> None:
    with pytest.raises(CredentialsError, match=message):
        TokenTable.parse(text, "tokens")


def test_a_tokens_file_others_can_read_is_reported(tmp_path: Path) -> None:
    path = tmp_path / "tokens"
    path.write_text(f"robot1 {TOKEN}\n", encoding="utf-8")
    path.chmod(0o600)
    assert loose_permissions(path) is None
    path.chmod(0o644)
    assert loose_permissions(path) == (f"the tokens file {path} can be read by its group and every user (mode 644); "
                                       f"make it private: chmod 600 {path}")
    with pytest.raises(CredentialsError, match="expected a readable tokens file"):
        TokenTable.load(tmp_path / "missing")


@pytest.mark.parametrize(("text", "token"), [
    ("tok-1\n", "tok-1"),
    ("# robot1's, nobody else's\n  tok-1  \n", "tok-1"),
    ("robot1 tok-1 # its own line\n", "tok-1"),
    ("ROBOT1 tok-1\n", "tok-1"),
])
def test_a_robots_token_file_is_a_bare_token_or_its_own_line(text: str, token: str) -> None:
    assert own_token(text, "robot1", "robot1.token") == token


@pytest.mark.parametrize(("text", "message"), [
    ("", r"expected robot1's own token in robot1.token \(a bare token, or one line 'robot1 TOKEN'\), found none"),
    ("robot1 tok-1\nrobot2 tok-2\n", r"found the tokens of robot2 too: that is a fleet's tokens file"),
    ("robot2 tok-2\n", r"found only the tokens of robot2: that is a fleet's tokens file"),
    ("robot2 a\nrobot3 b\nrobot4 c\nrobot5 d\n", r"found only the tokens of robot2, robot3, robot4 and 1 more:"),
    ("tok-1\ntok-2\n", r"found a bare token beside other lines"),
    ('"quoted"\n', r"robot1.token: expected a token of printable ASCII"),
])
def test_a_robots_token_file_holding_others_tokens_is_refused_saying_why(text: str, message: str) -> None:
    with pytest.raises(CredentialsError, match=message):
        own_token(text, "robot1", "robot1.token")


def test_a_robots_token_file_is_read_from_disk(tmp_path: Path) -> None:
    path = tmp_path / "robot1.token"
    path.write_text("robot1 tok-1\n", encoding="utf-8")
    assert load_own_token(path, "robot1") == "tok-1"
    with pytest.raises(CredentialsError, match="expected a readable token file"):
        load_own_token(tmp_path / "missing", "robot1")


def test_a_certificate_names_its_cn_and_dns_alt_names_not_its_addresses() -> None:
    certificate = {"subject": ((("organizationName", "Bay 2"),), (("commonName", "Robot1"),)),
                   "subjectAltName": (("DNS", "robot1"), ("DNS", "forklift-7"), ("IP Address", "127.0.0.1"))}
    assert certificate_names(certificate) == {"robot1", "forklift-7"}
    assert certificate_names({}) == frozenset() and certificate_names(None) == frozenset()


def test_the_authenticate_request_on_the_wire() -> None:
    message = request_authenticate("robot1", TOKEN, id="r1-auth", sender="robot1", receiver="workstation")
    line = clamr.encode(message)
    assert line == (b'(REQUEST :sender robot1 :receiver workstation :id r1-auth :action AUTHENTICATE '
                    b':params (:robot robot1 :token "s3cret-robot1-token"))\n')
    assert presented_credentials(clamr.decode(line)) == ("robot1", TOKEN)
    assert presented_credentials(clamr.request("AUTHENTICATE", {"robot": "robot1", "token": "bare"})) is None


# ------------------------------------------------------------------ TLS


def test_tls_carries_clamr_and_a_plain_peer_gets_nothing(pki: Pki) -> None:
    async def main() -> None:
        server = await serve(echo_status, ssl=server_context(pki.server_cert, pki.server_key))
        async with server:
            async with await ClamrClient.connect("127.0.0.1", server.port, ssl=client_context(pki.ca),
                                                 keepalive_s=None) as client:
                reply = await client.request(clamr.query_status(id="q1"))
                assert reply.param("tls") == clamr.Symbol("yes")
            # A plain-TCP peer speaks CLAMR to a TLS port: the handshake fails, it is closed, no handler runs.
            reader, writer = await asyncio.open_connection("127.0.0.1", server.port)
            writer.write(clamr.encode(clamr.query_status(id="q2")))
            try:
                answer = await asyncio.wait_for(reader.read(), 15)
            except ConnectionError:
                answer = b""
            assert b"INFORM" not in answer  # at most a TLS alert, then the end
            writer.close()
            assert server.connections == 0

    run(main())


def test_a_client_that_does_not_trust_the_server_fails_with_a_clear_reason(pki: Pki) -> None:
    async def main() -> None:
        server = await serve(echo_status, ssl=server_context(pki.rogue_server_cert, pki.rogue_server_key))
        async with server:
            with pytest.raises(ssl.SSLCertVerificationError) as info:
                await ClamrClient.connect("127.0.0.1", server.port, ssl=client_context(pki.ca), keepalive_s=None)
            assert tls_failure(info.value) == ("the peer's certificate is not trusted: unable to get local "
                                               "issuer certificate")

    run(main())


def test_mutual_tls_refuses_clients_without_a_certificate_from_the_ca(pki: Pki) -> None:
    async def main() -> None:
        server = await serve(echo_status, ssl=server_context(pki.server_cert, pki.server_key, pki.ca))
        async with server:
            good = client_context(pki.ca, pki.client_cert, pki.client_key)
            async with await ClamrClient.connect("127.0.0.1", server.port, ssl=good, keepalive_s=None) as client:
                assert (await client.request(clamr.query_status(id="q1"))).action == clamr.STATUS
            for context in (client_context(pki.ca), client_context(pki.ca, pki.rogue_client_cert,
                                                                   pki.rogue_client_key)):
                # TLS 1.3 finishes the client's handshake first: the refusal shows on the first read or write.
                with pytest.raises((ssl.SSLError, ConnectionError, clamr.ClamrError)):
                    client = await ClamrClient.connect("127.0.0.1", server.port, ssl=context, keepalive_s=None)
                    try:
                        await client.request(clamr.query_status(id="q2"), timeout=10)
                    finally:
                        await client.aclose()

    run(main())


def test_unusable_credential_files_are_one_line_errors(pki: Pki, tmp_path: Path) -> None:
    with pytest.raises(CredentialsError, match="expected a PEM certificate at .*nothing.pem, found no such file"):
        server_context(tmp_path / "nothing.pem", pki.server_key)
    with pytest.raises(CredentialsError, match="to be PEM files that belong together"):
        server_context(pki.server_cert, pki.client_key)
    with pytest.raises(CredentialsError, match="together"):
        client_context(pki.ca, pki.client_cert)
    not_pem = tmp_path / "ca.pem"
    not_pem.write_text("hello\n", encoding="utf-8")
    with pytest.raises(CredentialsError, match="to hold PEM CA certificates"):
        client_context(not_pem)


# ------------------------------------------------------------------ AUTHENTICATE


async def gatekeeper(stream: ClamrStream, tokens: TokenTable, admitted: list[str | None]) -> None:
    ids = iter(range(1, 100))
    robot = await admit(stream, tokens, next_id=lambda: f"ws-{next(ids)}", sender="workstation", timeout_s=1.0)
    admitted.append(robot)
    if robot is not None:
        await echo_status(stream)


def test_authenticate_admits_the_right_token_and_refuses_the_rest() -> None:
    tokens = TokenTable({"robot1": TOKEN})
    admitted: list[str | None] = []

    async def main() -> None:
        server = await serve(lambda s: gatekeeper(s, tokens, admitted))
        async with server:
            async with await ClamrClient.connect("127.0.0.1", server.port, sender="robot1",
                                                 keepalive_s=None) as client:
                await authenticate(client, "robot1", TOKEN)
                assert (await client.request(clamr.query_status())).action == clamr.STATUS
            async with await ClamrClient.connect("127.0.0.1", server.port, keepalive_s=None) as client:
                with pytest.raises(Unauthorized, match="expected the peer to accept robot1's token, found it "
                                                       "refused: unauthorized: expected a token"):
                    await authenticate(client, "robot1", TOKEN + "x")
                assert isinstance(await client.next_incoming(timeout=10), ConnectionClosed)
            async with await ClamrClient.connect("127.0.0.1", server.port, keepalive_s=None) as client:
                reply = await client.request(clamr.query_status())  # skips AUTHENTICATE
                assert reply.is_failure and reply.param("code") == clamr.Symbol("unauthorized")
                assert "expected REQUEST AUTHENTICATE" in str(reply.param("reason"))
                assert isinstance(await client.next_incoming(timeout=10), ConnectionClosed)
            async with await ClamrClient.connect("127.0.0.1", server.port, keepalive_s=None) as client:
                silence = await client.next_incoming(timeout=10)  # says nothing: refused after the auth timeout
                assert isinstance(silence, Message) and silence.param("code") == clamr.Symbol("unauthorized")
        assert admitted == ["robot1", None, None, None]

    run(main())


def test_over_mutual_tls_the_certificate_must_name_the_robot_that_authenticates(pki: Pki) -> None:
    tokens = TokenTable({"robot1": TOKEN, "robot2": "s3cret-robot2-token"})
    admitted: list[str | None] = []

    async def main() -> None:
        server = await serve(lambda s: gatekeeper(s, tokens, admitted),
                             ssl=server_context(pki.server_cert, pki.server_key, pki.ca))
        async with server:
            own = client_context(pki.ca, pki.client_cert, pki.client_key)            # robot1's certificate
            async with await ClamrClient.connect("localhost", server.port, ssl=own, keepalive_s=None) as client:
                await authenticate(client, "robot1", TOKEN)
            crossed = client_context(pki.ca, pki.robot2_cert, pki.robot2_key)        # robot2's, robot1's token
            async with await ClamrClient.connect("localhost", server.port, ssl=crossed, keepalive_s=None) as client:
                with pytest.raises(Unauthorized, match="expected a client certificate naming robot1 .*found one "
                                                       "naming robot2"):
                    await authenticate(client, "robot1", TOKEN)
                assert isinstance(await client.next_incoming(timeout=10), ConnectionClosed)
            async with await ClamrClient.connect("localhost", server.port, ssl=crossed, keepalive_s=None) as client:
                await authenticate(client, "robot2", "s3cret-robot2-token")              # named by its DNS SAN
        assert admitted == ["robot1", None, "robot2"]

    run(main())


# ------------------------------------------------------------------ limits


def test_a_slow_peer_is_cut_at_the_line_deadline_though_it_never_idles() -> None:
    outcome: list[BaseException] = []

    async def watched(stream: ClamrStream) -> None:
        try:
            async for _ in stream:
                pass
        except ClamrTimeout as exc:
            outcome.append(exc)

    async def main() -> None:
        server = await serve(watched, read_timeout_s=5.0, line_deadline_s=0.5)
        async with server:
            reader, writer = await asyncio.open_connection("127.0.0.1", server.port)
            for byte in b"(REQUEST :id r1-1 :action PLAN":
                writer.write(bytes([byte]))
                try:
                    await asyncio.wait_for(reader.read(1), 0.05)  # one byte each 50 ms: never idle for 5 s
                    break  # the server closed (EOF, or the reset of an abort)
                except TimeoutError:
                    continue
                except ConnectionError:
                    break
            writer.close()
            if server.handlers:
                await asyncio.wait(server.handlers, timeout=10)
        assert len(outcome) == 1 and isinstance(outcome[0], SlowPeer)
        assert str(outcome[0]).startswith("expected a started line to end within 0.5 s, found ")

    run(main())


def test_connections_past_the_cap_from_one_address_are_refused_with_a_reason() -> None:
    async def main() -> None:
        server = await serve(echo_status, max_per_host=2, name="workstation")
        async with server:
            kept = [await ClamrClient.connect("127.0.0.1", server.port, keepalive_s=None) for _ in range(2)]
            for client in kept:
                assert (await client.request(clamr.query_status())).action == clamr.STATUS
            extra = await ClamrClient.connect("127.0.0.1", server.port, keepalive_s=None)
            refusal = await extra.next_incoming(timeout=10)
            assert isinstance(refusal, Message) and refusal.param("code") == clamr.Symbol("limit")
            assert refusal.param("reason") == ("limit: expected at most 2 connections from 127.0.0.1 at once, "
                                               "found more; close one first")
            assert isinstance(await extra.next_incoming(timeout=10), ConnectionClosed)
            await extra.aclose()
            await kept[0].aclose()
            while server.connections > 1:  # the kept one's handler ends once it reads our close
                await asyncio.wait(server.handlers, return_when=asyncio.FIRST_COMPLETED)
            again = await ClamrClient.connect("127.0.0.1", server.port, keepalive_s=None)
            assert (await again.request(clamr.query_status())).action == clamr.STATUS
            assert server.refused == 1
            for client in (again, kept[1]):
                await client.aclose()

    run(main())

