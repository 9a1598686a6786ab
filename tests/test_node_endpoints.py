"""Endpoint precedence of the node (docs/node.md, "Endpoint precedence"), over real zenoh
sessions on 127.0.0.1 with TLS certificates made here (a self-signed CA, a "localhost" server
certificate that also covers 127.0.0.1, a client certificate).

1. a zenoh config file listening on TLS + the YAML's plain TCP ``node.listen``, no CLI
   endpoint: ``redctl serve`` refuses (exit 2) and names both;
2. the same with ``--listen``: the node listens there (a client on it gets commands);
3. only the file sets endpoints: a TLS client (trusting the CA) gets commands, a plain TCP
   client on the same port gets none.
"""

from __future__ import annotations

import datetime
import ipaddress
import json
import os
import shutil
import signal
import subprocess
import sys
from contextlib import contextmanager
from pathlib import Path

import pytest

from controller.config import load_config
from controller.errors import ConfigError
from controller.node.client import Background, NodeClient
from controller.node.node import ControlNode, NodeOptions
from controller.node.session import EndpointConflictError, SessionSettings, free_tcp_port
from controller.runtime import Controller

ROOT = Path(__file__).resolve().parents[1]
PANDA = str(ROOT / "config" / "panda.yaml")
NS = "redctl/panda"
PANDA_LISTEN = "tcp/127.0.0.1:7447"  # config/panda.yaml's node.listen (nothing binds it here)
#: how long a client waits for the first command (a serve subprocess imports and builds first)
FIRST_COMMAND_S = 30.0
#: how long a client that must get nothing listens after the node is known to publish
SILENCE_S = 1.5


# ---------------------------------------------------------------------------- certificates
def _pki_cryptography(d: Path) -> None:
    from cryptography import x509
    from cryptography.hazmat.primitives import hashes, serialization
    from cryptography.hazmat.primitives.asymmetric import ec
    from cryptography.x509.oid import ExtendedKeyUsageOID, NameOID

    now = datetime.datetime.now(datetime.timezone.utc)
    start, end = now - datetime.timedelta(minutes=5), now + datetime.timedelta(days=1)

    def write_key(key, path: Path) -> None:
        path.write_bytes(key.private_bytes(serialization.Encoding.PEM,
                                           serialization.PrivateFormat.PKCS8,
                                           serialization.NoEncryption()))

    ca_key = ec.generate_private_key(ec.SECP256R1())
    ca_name = x509.Name([x509.NameAttribute(NameOID.COMMON_NAME, "redctl test CA")])
    ca = (x509.CertificateBuilder().subject_name(ca_name).issuer_name(ca_name)
          .public_key(ca_key.public_key()).serial_number(x509.random_serial_number())
          .not_valid_before(start).not_valid_after(end)
          .add_extension(x509.BasicConstraints(ca=True, path_length=None), critical=True)
          .add_extension(x509.KeyUsage(digital_signature=True, content_commitment=False,
                                       key_encipherment=False, data_encipherment=False,
                                       key_agreement=False, key_cert_sign=True, crl_sign=True,
                                       encipher_only=False, decipher_only=False), critical=True)
          .add_extension(x509.SubjectKeyIdentifier.from_public_key(ca_key.public_key()),
                         critical=False)
          .sign(ca_key, hashes.SHA256()))
    (d / "ca.pem").write_bytes(ca.public_bytes(serialization.Encoding.PEM))
    for name, usage in (("server", ExtendedKeyUsageOID.SERVER_AUTH),
                        ("client", ExtendedKeyUsageOID.CLIENT_AUTH)):
        key = ec.generate_private_key(ec.SECP256R1())
        san = [x509.DNSName("localhost"), x509.IPAddress(ipaddress.ip_address("127.0.0.1"))]
        cert = (x509.CertificateBuilder()
                .subject_name(x509.Name([x509.NameAttribute(NameOID.COMMON_NAME, "localhost")]))
                .issuer_name(ca_name).public_key(key.public_key())
                .serial_number(x509.random_serial_number())
                .not_valid_before(start).not_valid_after(end)
                .add_extension(x509.SubjectAlternativeName(san), critical=False)
                .add_extension(x509.BasicConstraints(ca=False, path_length=None), critical=True)
                .add_extension(x509.ExtendedKeyUsage([usage]), critical=False)
                .add_extension(x509.AuthorityKeyIdentifier.from_issuer_public_key(
                    ca_key.public_key()), critical=False)
                .sign(ca_key, hashes.SHA256()))
        (d / f"{name}.pem").write_bytes(cert.public_bytes(serialization.Encoding.PEM))
        write_key(key, d / f"{name}-key.pem")


def _pki_openssl(d: Path) -> None:
    def run(*args: str) -> None:
        subprocess.run(["openssl", *args], cwd=d, check=True, capture_output=True, timeout=60)

    ec_key = ["-newkey", "ec", "-pkeyopt", "ec_paramgen_curve:prime256v1", "-nodes"]
    (d / "ca.cnf").write_text("basicConstraints=critical,CA:TRUE\n"
                              "keyUsage=critical,keyCertSign,cRLSign,digitalSignature\n")
    run("req", "-new", *ec_key, "-keyout", "ca-key.pem", "-out", "ca.csr",
        "-subj", "/CN=redctl test CA")
    run("x509", "-req", "-in", "ca.csr", "-signkey", "ca-key.pem", "-out", "ca.pem",
        "-days", "1", "-extfile", "ca.cnf")
    for name, usage in (("server", "serverAuth"), ("client", "clientAuth")):
        (d / f"{name}.cnf").write_text("subjectAltName=DNS:localhost,IP:127.0.0.1\n"
                                       f"basicConstraints=critical,CA:FALSE\n"
                                       f"extendedKeyUsage={usage}\n")
        run("req", "-new", *ec_key, "-keyout", f"{name}-key.pem", "-out", f"{name}.csr",
            "-subj", "/CN=localhost")
        run("x509", "-req", "-in", f"{name}.csr", "-CA", "ca.pem", "-CAkey", "ca-key.pem",
            "-set_serial", str(int.from_bytes(os.urandom(8), "big")), "-out", f"{name}.pem",
            "-days", "1", "-extfile", f"{name}.cnf")


@pytest.fixture
def pki(tmp_path):
    """``tmp_path/pki`` with ca.pem, server.pem / server-key.pem, client.pem / client-key.pem."""
    d = tmp_path / "pki"
    d.mkdir()
    try:
        import cryptography  # noqa: F401
    except ImportError:
        if shutil.which("openssl") is None:
            pytest.skip("no way to make test certificates: neither the 'cryptography' package "
                        "nor an 'openssl' executable is available")
        _pki_openssl(d)
    else:
        _pki_cryptography(d)
    return d


def tls_node_file(path: Path, pki: Path, port: int, *, mtls: bool = False) -> Path:
    """A whole zenoh config for the node: peer, no multicast, TLS listen on 127.0.0.1:port."""
    tls = {"listen_private_key": str(pki / "server-key.pem"),
           "listen_certificate": str(pki / "server.pem")}
    if mtls:
        tls.update(root_ca_certificate=str(pki / "ca.pem"), enable_mtls=True)
    path.write_text(json.dumps({
        "mode": "peer", "scouting": {"multicast": {"enabled": False}},
        "listen": {"endpoints": [f"tls/127.0.0.1:{port}"]},
        "transport": {"link": {"tls": tls}}}, indent=2))
    return path


def tls_client(port: int, pki: Path, **tls: object) -> SessionSettings:
    """A client connecting to ``tls/127.0.0.1:port``, trusting the test CA."""
    return SessionSettings(connect=(f"tls/127.0.0.1:{port}",), role="client", zenoh_config={
        "transport": {"link": {"tls": {"root_ca_certificate": str(pki / "ca.pem"), **tls}}}})


def plain_client(port: int) -> SessionSettings:
    return SessionSettings(connect=(f"tcp/127.0.0.1:{port}",), role="client")


# ---------------------------------------------------------------------------- redctl serve
def _redctl() -> list[str]:
    exe = Path(sys.executable).with_name("redctl")
    return [str(exe), "serve"] if exe.exists() else [sys.executable, "-m",
                                                     "controller.node.cli_serve"]


def serve_cmd(config: str, *args: str, duration: float = 60.0) -> list[str]:
    return [*_redctl(), config, "--rate", "200", "--duration", str(duration), *args]


@contextmanager
def serving(config: str, *args: str):
    """``redctl serve`` in a subprocess; stopped with SIGTERM on exit.

    Yields ``(proc, stderr)``; ``stderr()`` is the whole stderr once the process ended.
    """
    proc = subprocess.Popen(serve_cmd(config, *args), stdout=subprocess.DEVNULL,
                            stderr=subprocess.PIPE, text=True,
                            env={**os.environ, "PYTHONUNBUFFERED": "1"})
    out: list[str] = []

    def stderr() -> str:
        if proc.poll() is None:
            proc.send_signal(signal.SIGTERM)
        if not out:
            out.append(proc.communicate(timeout=10.0)[1])
        return out[0]

    try:
        yield proc, stderr
    finally:
        if proc.poll() is None:
            proc.send_signal(signal.SIGTERM)
            try:
                proc.wait(timeout=10.0)
            except subprocess.TimeoutExpired:
                proc.kill()
                proc.wait()


def gets_commands(settings: SessionSettings, timeout: float, proc=None) -> bool:
    """Whether a client with ``settings`` receives a node command within ``timeout`` s."""
    with settings.open() as session:
        client = NodeClient(session, NS)
        try:
            return client.wait_for(lambda: client.last_command() is not None or
                                   (proc is not None and proc.poll() is not None), timeout) \
                and client.last_command() is not None
        finally:
            client.close()


def yaml_without_listen(tmp_path: Path) -> str:
    """config/panda.yaml without its ``node.listen`` (JSON is YAML)."""
    raw = dict(load_config(PANDA).raw)
    raw["node"] = {k: v for k, v in raw["node"].items() if k != "listen"}
    path = tmp_path / "panda_no_listen.yaml"
    path.write_text(json.dumps(raw))
    return str(path)


# ---------------------------------------------------------------------------- the three cases
def test_file_tls_and_yaml_tcp_differ_serve_refuses_naming_both(tmp_path, pki):
    port = free_tcp_port()
    zfile = tls_node_file(tmp_path / "node-tls.json5", pki, port)
    done = subprocess.run(serve_cmd(PANDA, "--zenoh-config", str(zfile)), check=False,
                          capture_output=True, text=True, timeout=60,
                          env={**os.environ, "PYTHONUNBUFFERED": "1"})
    assert done.returncode == 2, done.stderr
    err = done.stderr
    assert "Traceback" not in err
    assert "conflicting listen endpoints" in err
    # both lists, and where each came from (file and key)
    assert f"listen/endpoints of --zenoh-config {zfile} = ['tls/127.0.0.1:{port}']" in err
    assert f"node.listen of {PANDA} = ['{PANDA_LISTEN}']" in err
    assert "--listen" in err  # the way out
    assert "redctl serve: redctl/panda at" not in err  # it never started


def test_cli_listen_wins_over_file_and_yaml(tmp_path, pki):
    tls_port, cli_port = free_tcp_port(), free_tcp_port()
    zfile = tls_node_file(tmp_path / "node-tls.json5", pki, tls_port)
    cli_ep = f"tcp/127.0.0.1:{cli_port}"
    with serving(PANDA, "--zenoh-config", str(zfile), "--listen", cli_ep) as (proc, stderr):
        assert gets_commands(plain_client(cli_port), FIRST_COMMAND_S, proc), stderr()
        err = stderr()
    assert proc.returncode == 0, err
    start = next(line for line in err.splitlines() if "listening on" in line)
    assert f"listening on ['{cli_ep}'] (from --listen, overriding" in start
    assert f"tls/127.0.0.1:{tls_port}" in start and PANDA_LISTEN in start  # what it overrode


def test_only_the_file_sets_tls_then_tls_clients_only(tmp_path, pki):
    port = free_tcp_port()
    zfile = tls_node_file(tmp_path / "node-tls.json5", pki, port)
    yaml = yaml_without_listen(tmp_path)
    with serving(yaml, "--zenoh-config", str(zfile)) as (proc, stderr):
        assert gets_commands(tls_client(port, pki), FIRST_COMMAND_S, proc), stderr()
        assert proc.poll() is None  # publishing right now
        assert not gets_commands(plain_client(port), SILENCE_S)  # plain TCP on the TLS port
        assert proc.poll() is None
        err = stderr()
    assert proc.returncode == 0, err
    assert (f"listening on ['tls/127.0.0.1:{port}'] (from listen/endpoints of --zenoh-config "
            f"{zfile})") in err


# ---------------------------------------------------------------------------- mTLS (docs)
def test_mtls_client_needs_enable_mtls_and_its_certificate(tmp_path, pki):
    """The docs' claim: a client of an mTLS node sets enable_mtls and its own certificate."""
    port = free_tcp_port()
    zfile = tls_node_file(tmp_path / "node-mtls.json5", pki, port, mtls=True)
    node_settings = SessionSettings.from_sources({}, zenoh_config=str(zfile))
    assert node_settings.listen == () and "--zenoh-config" in node_settings.origin["listen"]
    controller = Controller.from_config(load_config(PANDA))
    cert = {"connect_private_key": str(pki / "client-key.pem"),
            "connect_certificate": str(pki / "client.pem")}
    with node_settings.open() as session:
        node = ControlNode(controller, session, NodeOptions(namespace=NS))
        with Background(node):
            assert gets_commands(tls_client(port, pki, enable_mtls=True, **cert), 10.0)
            assert not gets_commands(tls_client(port, pki, **cert), SILENCE_S)  # no enable_mtls
            assert not gets_commands(tls_client(port, pki), SILENCE_S)  # no certificate
        node.close()


# ---------------------------------------------------------------------------- the rule itself
def _file(tmp_path: Path, listen=None, connect=None) -> str:
    doc: dict = {"mode": "peer"}
    if listen is not None:
        doc["listen"] = {"endpoints": listen}
    if connect is not None:
        doc["connect"] = {"endpoints": connect}
    path = tmp_path / "z.json5"
    path.write_text(json.dumps(doc))
    return str(path)


A, B, C = "tcp/127.0.0.1:7101", "tls/127.0.0.1:7102", "tcp/127.0.0.1:7103"


def test_precedence_rule_without_sessions(tmp_path):
    # equal sets (any order): accepted, the YAML's list (the same) is used
    f = _file(tmp_path, listen=[B, A])
    s = SessionSettings.from_sources({"listen": [A, B]}, zenoh_config=f, yaml_file="y.yaml")
    assert set(s.listen) == {A, B} and s.origin["listen"].startswith("node.listen of y.yaml")
    # only the YAML: the YAML's; only the file: the file's, left in place
    s = SessionSettings.from_sources({"listen": [A]}, zenoh_config=_file(tmp_path))
    assert s.listen == (A,)
    s = SessionSettings.from_sources({}, zenoh_config=_file(tmp_path, listen=[B]))
    assert s.listen == () and s.origin["listen"] == f"listen/endpoints of --zenoh-config {f}"
    assert json.loads(s.zenoh_config_object().get_json("listen/endpoints")) == [B]
    # connect is resolved on its own: a listen given on the CLI does not settle it
    f = _file(tmp_path, connect=[B])
    with pytest.raises(EndpointConflictError) as info:
        SessionSettings.from_sources({"connect": [C]}, listen=[A], zenoh_config=f)
    assert info.value.kind == "connect"
    assert info.value.sources == [(f"connect/endpoints of --zenoh-config {f}", (B,)),
                                  ("node.connect", (C,))]
    s = SessionSettings.from_sources({"connect": [C]}, connect=[A], zenoh_config=f)
    assert s.connect == (A,) and s.origin["connect"].startswith("--connect, overriding")
    # the YAML's node.zenoh_config (a file, as config.py resolves it) counts as the file
    f = _file(tmp_path, listen=[B])
    with pytest.raises(EndpointConflictError, match="node.zenoh_config"):
        SessionSettings.from_sources({"listen": [A], "zenoh_config": f})
    # ... and so does a mapping's listen/endpoints
    with pytest.raises(EndpointConflictError, match="node.zenoh_config listen/endpoints"):
        SessionSettings.from_sources({"listen": [A], "zenoh_config": {"listen/endpoints": [B]}})
    # a client (sim, demo) connects to the YAML's node.listen: the same rule for its connect
    f = _file(tmp_path, connect=[B])
    with pytest.raises(EndpointConflictError, match=r"node.listen \+ node.connect"):
        SessionSettings.from_sources({"listen": [A]}, zenoh_config=f, role="client")


def test_invalid_zenoh_config_file_is_a_config_error(tmp_path):
    bad = tmp_path / "bad.json5"
    bad.write_text('{ listen: { endpoints: "tcp/127.0.0.1:1" } }')  # a string, not a list
    with pytest.raises(ConfigError) as info:
        SessionSettings.from_sources({}, zenoh_config=str(bad))
    assert not isinstance(info.value, EndpointConflictError)
    assert "--zenoh-config: not a valid zenoh config file" in str(info.value)
    assert str(bad) in str(info.value)


def test_start_line_reads_back_a_running_session(tmp_path):
    """Without TLS: the start line lists the YAML's endpoints when only the YAML sets them."""
    port = free_tcp_port()
    raw = dict(load_config(PANDA).raw)
    raw["node"] = {**raw["node"], "listen": [f"tcp/127.0.0.1:{port}"]}
    yaml = tmp_path / "panda_port.yaml"
    yaml.write_text(json.dumps(raw))
    with serving(str(yaml)) as (proc, stderr):
        assert gets_commands(plain_client(port), FIRST_COMMAND_S, proc), stderr()
        err = stderr()
    assert f"listening on ['tcp/127.0.0.1:{port}'] (from node.listen of {yaml})" in err
