"""apf_explorer.rosguard: rospy's TCPROS handshake read with a size limit and a deadline,
installed by every process that runs a rospy node (no ROS master needed)."""
import ast
import glob
import io
import os
import socket
import threading
import time

import pytest
from rosgraph.network import (ROSHandshakeException, encode_ros_handshake_header,
                              read_ros_handshake_header)

from apf_explorer import rosguard

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
HEADER = {'topic': '/scan', 'type': 'sensor_msgs/LaserScan', 'md5sum': '*',
          'callerid': '/navigation', 'tcp_nodelay': '1'}
# what the master sends when it calls shutdown on a node's old XML-RPC address
HTTP_POST = (b"POST /RPC2 HTTP/1.1\r\nHost: 127.0.0.1:35445\r\nAccept-Encoding: gzip\r\n"
             b"Content-Type: text/xml\r\nUser-Agent: Python-xmlrpc/3.11\r\n"
             b"Content-Length: 250\r\n\r\n")


@pytest.fixture
def pair():
    a, b = socket.socketpair()
    yield a, b
    a.close()
    b.close()


def test_a_valid_header_reads_as_rosgraph_reads_it_leftovers_kept(pair):
    sender, receiver = pair
    sender.sendall(encode_ros_handshake_header(HEADER) + b"\x05\x00\x00\x00hello")
    buf = io.BytesIO()
    assert rosguard.read_handshake_header(receiver, buf, 4096) == HEADER
    assert buf.getvalue() == b"\x05\x00\x00\x00hello"       # the first message, kept
    sender.sendall(encode_ros_handshake_header(HEADER))
    assert read_ros_handshake_header(receiver, io.BytesIO(), 4096) == HEADER


def test_a_header_sent_in_pieces_is_put_together(pair):
    sender, receiver = pair
    data = encode_ros_handshake_header(HEADER)

    def trickle():
        for i in range(0, len(data), 7):
            sender.sendall(data[i:i + 7])
            time.sleep(0.005)
    writer = threading.Thread(target=trickle)
    writer.start()
    try:
        assert rosguard.read_handshake_header(receiver, io.BytesIO(), 4096) == HEADER
    finally:
        writer.join()


def test_an_http_request_is_refused_at_once_not_waited_for(pair):
    sender, receiver = pair
    sender.sendall(HTTP_POST)                   # and the peer waits for a reply
    start = time.monotonic()
    with pytest.raises(ROSHandshakeException, match="not TCPROS"):
        rosguard.read_handshake_header(receiver, io.BytesIO(), 4096, timeout=30.0)
    assert time.monotonic() - start < 5.0
    assert receiver.gettimeout() is None        # the socket's own timeout restored


def test_rosgraphs_own_reader_would_wait_for_that_request_for_ever(pair):
    sender, receiver = pair
    sender.sendall(HTTP_POST)
    receiver.settimeout(0.3)                    # stands for "for ever"
    with pytest.raises(socket.timeout):
        read_ros_handshake_header(receiver, io.BytesIO(), 4096)


def test_a_silent_peer_is_dropped_after_the_deadline(pair):
    _, receiver = pair
    start = time.monotonic()
    with pytest.raises(ROSHandshakeException, match="within"):
        rosguard.read_handshake_header(receiver, io.BytesIO(), 4096, timeout=0.2)
    assert 0.15 < time.monotonic() - start < 5.0
    receiver.settimeout(2.5)
    with pytest.raises(ROSHandshakeException):
        rosguard.read_handshake_header(receiver, io.BytesIO(), 4096, timeout=0.1)
    assert receiver.gettimeout() == 2.5


def test_a_peer_that_closes_first_is_an_error(pair):
    sender, receiver = pair
    sender.sendall(encode_ros_handshake_header(HEADER)[:10])
    sender.close()
    with pytest.raises(ROSHandshakeException, match="terminated"):
        rosguard.read_handshake_header(receiver, io.BytesIO(), 4096)


def test_install_puts_the_guarded_reader_into_rospys_tcpros():
    from rospy.impl import tcpros_base
    rosguard.install()
    rosguard.install()
    assert tcpros_base.read_ros_handshake_header is rosguard.read_handshake_header


def _init_node_calls(path):
    """(function name, lines of its rosguard.install() calls, lines of its rospy.init_node
    calls) for each function of ``path`` that calls rospy.init_node."""
    tree = ast.parse(open(path).read(), path)
    found = []
    for fn in ast.walk(tree):
        if not isinstance(fn, (ast.FunctionDef, ast.AsyncFunctionDef)):
            continue
        calls = [(n.func.value.id, n.func.attr, n.lineno) for n in ast.walk(fn)
                 if isinstance(n, ast.Call) and isinstance(n.func, ast.Attribute)
                 and isinstance(n.func.value, ast.Name)]
        inits = [line for mod, attr, line in calls if (mod, attr) == ('rospy', 'init_node')]
        installs = [line for mod, attr, line in calls if (mod, attr) == ('rosguard', 'install')]
        if inits:
            found.append((fn.name, installs, inits))
    return found


def test_every_process_that_starts_a_rospy_node_installs_the_guard_first():
    paths = (glob.glob(os.path.join(ROOT, 'src', 'apf_explorer', '**', '*.py'),
                       recursive=True)
             + glob.glob(os.path.join(ROOT, 'test', 'rostest', '*.py'))
             + glob.glob(os.path.join(ROOT, 'test', 'integration', '*.py')))
    checked, missing = 0, []
    for path in paths:
        if path.endswith('interfaces.py'):
            continue                      # the scanner of init_node calls, not a caller
        for name, installs, inits in _init_node_calls(path):
            for line in inits:
                checked += 1
                if not any(i < line for i in installs):
                    missing.append("%s:%d (%s)" % (os.path.relpath(path, ROOT), line, name))
    assert checked >= 15, checked        # the nodes, benchmarks, demo and test fixtures
    assert not missing, missing
