"""A guard for rospy's TCPROS server: one bad inbound connection must not lock a node out.

rospy (ros_comm 1.15 as Debian ships it) accepts the connections of its TCPROS server
(topics and services) in one thread, and reads each connection's handshake header in
that same thread, from a blocking socket without a timeout, trusting the 4-byte length
that starts it. A peer that connects and sends anything else holds that thread for
ever, and from then on no subscriber or service client can connect to the node: the
kernel's accept backlog fills, and every new connection waits.

That peer exists. When a node registers under a name the master already knows (a node
restarted, as every test and campaign mission restarts ``/sim``), the master calls
``shutdown`` on the old node's XML-RPC address. If the old node is gone and the kernel
has given its port to the new node's TCPROS server, the master's HTTP request arrives
there: "POST" read as a length is 1.4 GB, and the server waits for it (roscpp drops a
header that claims more than a gigabyte; rospy does not). This was the rare
"subscriber connection never established" of the integration suite: a simulator whose
/clock, /scan and wheel topics no new node could reach, and a master thread waiting for
a reply.

:func:`install` replaces the handshake reader that rospy's TCPROS code uses with one
that refuses a header longer than :data:`MAX_HEADER_BYTES` at once and gives a peer
:data:`HANDSHAKE_TIMEOUT` seconds (wall time) to send its header; either failure raises
rosgraph's ``ROSHandshakeException``, on which rospy closes that connection, logs a
warning and accepts the next one. The socket's own timeout is restored afterwards, so a
connection that completed its handshake behaves as before. Every node of the package
calls :func:`install` before ``rospy.init_node``; so do the processes that run a rospy
node of their own (tests, benchmarks, the demo).
"""
import socket
import struct

#: a handshake header declaring more than this is not one [bytes]: message definitions
#: are a few kB; roscpp's limit is 1 GB, which an HTTP "POST" (1.4 GB) exceeds but "GET "
#: (0.5 GB) does not
MAX_HEADER_BYTES = 16 * 1024 * 1024
#: how long a peer may take to send its whole handshake header [s, wall time]
HANDSHAKE_TIMEOUT = 10.0

_installed = False


def read_handshake_header(sock, b, buff_size, timeout=None, max_bytes=MAX_HEADER_BYTES):
    """rosgraph.network.read_ros_handshake_header with a size limit and a deadline:
    the header's fields as a dict, leftover bytes kept in ``b`` as rosgraph keeps them.
    Raises rosgraph's ROSHandshakeException when the peer closes first, declares more
    than ``max_bytes`` or sends nothing for ``timeout`` s (default HANDSHAKE_TIMEOUT)."""
    from rosgraph.network import ROSHandshakeException, decode_ros_handshake_header
    old = sock.gettimeout()
    limit = HANDSHAKE_TIMEOUT if timeout is None else timeout
    sock.settimeout(limit if old is None else min(old, limit))
    try:
        while True:
            try:
                data = sock.recv(buff_size)
            except socket.timeout:
                raise ROSHandshakeException(
                    "no complete handshake header within %.0f s (%d bytes received)"
                    % (limit, b.tell())) from None
            if not data:
                raise ROSHandshakeException(
                    "connection from sender terminated before handshake header received. "
                    "%d bytes were received." % b.tell())
            b.write(data)
            if b.tell() < 4:
                continue
            value = b.getvalue()
            (size,) = struct.unpack('<I', value[:4])
            if size > max_bytes:
                raise ROSHandshakeException(
                    "a handshake header of %d bytes was announced (at most %d accepted; "
                    "the first bytes %r are not TCPROS)" % (size, max_bytes, value[:16]))
            if len(value) - 4 >= size:
                leftovers = value[size + 4:]
                b.truncate(len(leftovers))
                b.seek(0)
                b.write(leftovers)
                return decode_ros_handshake_header(value)
    finally:
        try:
            sock.settimeout(old)
        except OSError:
            pass                  # closed meanwhile


def install():
    """Make rospy's TCPROS code (server and client side) read handshake headers with
    :func:`read_handshake_header`. Idempotent; call it before ``rospy.init_node``."""
    global _installed
    if _installed:
        return
    from rospy.impl import tcpros_base
    tcpros_base.read_ros_handshake_header = read_handshake_header
    _installed = True
