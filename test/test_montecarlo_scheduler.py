"""
``quat_ref montecarlo --scheduler``: wrong addresses and peers end the command in one line.

An address that is none, a refused port, a silent peer and a peer that answers other bytes
each end the command with one line and exit 2, nothing run. The peers are the test's own TCP
servers on 127.0.0.1; port 1 on 127.0.0.1 is the refused one.
"""

import contextlib
import socket
import threading

import pytest
from quat_ref_node.cli import main
import yaml

CAMPAIGN = {'motions': [{'name': 'coning', 'model': 'coning', 'alpha': 0.02, 'omega': 30.0,
                         'dt': 0.002}],
            'errors': ['none'], 'seeds': [0], 'durations': [0.1], 'estimators': ['rotvec2']}


@contextlib.contextmanager
def loopback_server(answer: bytes):
    """Serve ``answer`` to every connection on 127.0.0.1 (b'' says nothing); yield the port."""
    listener = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
    listener.bind(('127.0.0.1', 0))
    listener.listen()
    stop = threading.Event()
    accepted = []

    def serve():
        while not stop.is_set():
            try:
                connection, _ = listener.accept()
            except OSError:  # the listener was closed
                return
            accepted.append(connection)  # kept open: a silent peer stays silent
            if answer:
                connection.sendall(answer)
    thread = threading.Thread(target=serve, daemon=True)
    thread.start()
    try:
        yield listener.getsockname()[1]
    finally:
        stop.set()
        listener.close()
        thread.join(timeout=10)
        for connection in accepted:
            connection.close()


def run_on(tmp_path, capsys, scheduler: str, *options: str) -> str:
    """Run the campaign on ``scheduler``; return the one error line after checking exit 2."""
    path = tmp_path / 'campaign.yaml'
    path.write_text(yaml.safe_dump(CAMPAIGN))
    out = tmp_path / 'results'
    assert main(['montecarlo', str(path), '--out', str(out), '--scheduler', scheduler,
                 *options]) == 2
    error = capsys.readouterr().err
    assert 'Traceback' not in error, error
    assert not (out / 'runs.parquet').exists()
    lines = [line for line in error.splitlines() if 'error:' in line]
    assert len(lines) == 1, error
    return lines[0]


@pytest.mark.parametrize('address', ['notaurl', 'http://127.0.0.1:8786', 'tcp://127.0.0.1',
                                     'tcp://127.0.0.1:0', 'tcp://127.0.0.1:99999',
                                     'tcp://:8786', 'tcp://127.0.0.1:8786/path',
                                     'tcp://' + 'h' * 200])
def test_an_address_that_is_no_tcp_host_and_port_is_refused_by_name(tmp_path, capsys,
                                                                    address):
    """The value quoted (cut after 160 characters, with its length) and the form expected."""
    line = run_on(tmp_path, capsys, address)
    shown = (repr(address) if len(address) < 159
             else f'{repr(address)[:160]}... ({len(address) + 2} characters)')
    assert line == (f'quat_ref montecarlo: error: --scheduler {shown} is invalid; expected '
                    'tcp://HOST:PORT, PORT in [1, 65535]')


def test_a_refused_connection_is_one_line(tmp_path, capsys):
    """Port 1 on the loopback: nothing listens there."""
    line = run_on(tmp_path, capsys, 'tcp://127.0.0.1:1')
    assert line == ('quat_ref montecarlo: error: --scheduler tcp://127.0.0.1:1: cannot connect '
                    '(Connection refused)')


def test_a_peer_announcing_a_huge_message_is_no_scheduler(tmp_path, capsys):
    """A length of 3 EiB is read as a refusal, not allocated."""
    with loopback_server(b'\xff' * 6 + b'\x2f\x00' + b'not dask') as port:
        line = run_on(tmp_path, capsys, f'tcp://127.0.0.1:{port}')
    assert line == (f'quat_ref montecarlo: error: the peer at --scheduler tcp://127.0.0.1:{port} '
                    f'is no Dask scheduler: it announced {0x2fffffffffffff} bytes, a handshake '
                    'has at most 65536')


def test_a_peer_closing_at_once_is_no_scheduler(tmp_path, capsys):
    """A few bytes and the end of the connection: no handshake."""
    with loopback_server(b'HTTP/1.1') as port:
        # 8 bytes: a length read from 'HTTP/1.1' is far too large.
        line = run_on(tmp_path, capsys, f'tcp://127.0.0.1:{port}')
    assert 'is no Dask scheduler' in line


def test_a_silent_peer_fails_after_the_connect_timeout(tmp_path, capsys):
    """It accepts and says nothing: the command gives up after --connect-timeout."""
    with loopback_server(b'') as port:
        line = run_on(tmp_path, capsys, f'tcp://127.0.0.1:{port}', '--connect-timeout', '0.5')
    assert line == (f'quat_ref montecarlo: error: --scheduler tcp://127.0.0.1:{port}: no Dask '
                    'scheduler answered within 0.5 s (--connect-timeout)')


@pytest.mark.parametrize('value', ['0', '-1', 'nan', '601'])
def test_a_connect_timeout_out_of_range_is_refused(tmp_path, capsys, value):
    """Seconds in (0, 600]."""
    line = run_on(tmp_path, capsys, 'tcp://127.0.0.1:1', '--connect-timeout', value)
    assert line == (f'quat_ref montecarlo: error: --connect-timeout {float(value)}: give '
                    'seconds in (0, 600]')
