"""Is a ROS node's process alive, and which is it? (rosgraph + XML-RPC, no rospy)

The master keeps a node registered after its process was killed (SIGKILL, a crash):
nothing unregisters it, so "listed by the master" does not mean "alive". A node's own
XML-RPC server answers ``getPid`` while its process lives; a dead process's port
refuses the connection at once. A process that is alive but stopped or starved may not
answer in time: that is :class:`NodeUnresponsive`, not death.
"""
import os
import socket
import xmlrpc.client
from urllib.parse import urlparse


class NodeGone(LookupError):
    """The node is not registered, or its process does not exist any more."""


class NodeUnresponsive(LookupError):
    """The node's XML-RPC server did not answer within the timeout."""


class _TimeoutTransport(xmlrpc.client.Transport):
    def __init__(self, timeout):
        super().__init__()
        self._timeout = timeout

    def make_connection(self, host):
        conn = super().make_connection(host)
        conn.timeout = self._timeout
        return conn


def local_hosts():
    """Names this machine's nodes advertise in their URIs."""
    names = {'localhost', '127.0.0.1', '::1', socket.gethostname()}
    for var in ('ROS_IP', 'ROS_HOSTNAME'):
        if os.environ.get(var):
            names.add(os.environ[var])
    return names


def node_uri(name, caller_id, master_uri=None):
    import rosgraph
    try:
        return rosgraph.Master(caller_id, master_uri=master_uri).lookupNode(name)
    except rosgraph.MasterError as err:
        raise NodeGone("no node %s registered (%s)" % (name, err))


def node_pid(name, caller_id, timeout=2.0, master_uri=None):
    """Pid of node ``name`` (global name), asked to the node itself. Raises NodeGone,
    NodeUnresponsive, or LookupError if it runs on another machine."""
    uri = node_uri(name, caller_id, master_uri)
    host = urlparse(uri).hostname
    if host not in local_hosts():
        raise LookupError("node %s runs on %s, not on this machine" % (name, host))
    try:
        code, msg, pid = xmlrpc.client.ServerProxy(
            uri, transport=_TimeoutTransport(timeout)).getPid(caller_id)
    except socket.timeout:
        raise NodeUnresponsive("node %s did not answer at %s within %.1f s"
                               % (name, uri, timeout))
    except (OSError, xmlrpc.client.Error) as err:
        raise NodeGone("node %s does not answer at %s (%s)" % (name, uri, err))
    if code != 1:
        raise NodeGone("node %s refused getPid: %s" % (name, msg))
    return int(pid)


def node_alive(name, caller_id, timeout=2.0, master_uri=None):
    """False when ``name`` is not registered or its process is gone; True otherwise
    (also when it is too slow to answer: that is not proof of death)."""
    try:
        node_pid(name, caller_id, timeout, master_uri)
    except NodeGone:
        return False
    except LookupError:
        return True
    return True
