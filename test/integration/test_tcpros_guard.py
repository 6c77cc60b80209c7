"""Integration: a node keeps accepting subscribers after a peer sent its TCPROS port
something that is not a handshake (apf_explorer.rosguard).

The case the suite met about once in a hundred tests: the master, calling ``shutdown``
on the XML-RPC address of a /sim that had gone, reached the new /sim's TCPROS server on
the same port; rospy read "POST" as a 1.4 GB header length and waited for it, and no
subscriber could connect to the simulator again. Here the test process sends that
request itself, then subscribes."""
import socket
import xmlrpc.client

import rosgraph
from sensor_msgs.msg import Imu

from apf_explorer import rosguard
from apf_explorer.testing.probe import TopicLog, wait_until

CALLER = '/apf_tcpros_guard_test'
HTTP_POST = (b"POST /RPC2 HTTP/1.1\r\nHost: 127.0.0.1\r\nContent-Type: text/xml\r\n"
             b"Content-Length: 250\r\n\r\n")


def _tcpros_address(node, topic):
    """(host, port) of ``node``'s TCPROS server, asked as a subscriber asks for ``topic``."""
    uri = rosgraph.Master(CALLER).lookupNode(node)
    code, message, protocol = xmlrpc.client.ServerProxy(uri).requestTopic(
        CALLER, topic, [['TCPROS']])
    assert code == 1, message
    return protocol[1], protocol[2]


def test_the_simulator_refuses_an_http_request_and_still_takes_subscribers(ros_env, start_sim):
    from rospy.impl.registration import get_topic_manager
    assert not get_topic_manager().has_subscription('/imu')   # a new connection follows
    launch, _ = start_sim('tcpros_guard')
    log = None
    try:
        host, port = _tcpros_address('/sim', '/imu')
        hostile = socket.create_connection((host, port), timeout=10.0)
        try:
            hostile.sendall(HTTP_POST)
            hostile.settimeout(rosguard.HANDSHAKE_TIMEOUT + 30.0)
            try:
                reply = hostile.recv(4096)
            except ConnectionResetError:
                reply = b''
            assert reply == b'', reply          # closed by the simulator, not waited on
        finally:
            hostile.close()
        log = TopicLog('/imu', Imu, keep=False)
        wait_until(lambda: log.count >= 10, 60.0, "10 /imu messages on a new subscription "
                   "after the refused request (log %s)" % launch.log_path)
        assert launch.poll() is None
    finally:
        if log is not None:
            log.unregister()
        ros_env.terminate(launch)
