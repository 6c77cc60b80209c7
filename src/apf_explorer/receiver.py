"""One thread receives every topic of a node (issue 13): rospy's subscriber transport, read
from a single ``selectors`` loop instead of one blocking thread per connection.

Why
    rospy gives each subscribed connection a thread blocked in ``recv``. At a few hundred
    messages per simulated second (the odometry takes 550: encoders, IMU and its 200 Hz
    clock) each message wakes its own thread, which then has to take the GIL from the
    others. Measured here: 39-50 us of the subscriber's CPU per message with rospy's
    threads, against 21-27 us with this receiver. The setup was three Float64 topics
    in bursts of three at 200 Hz, three runs each (docs/performance.md, ninth round).
    A publisher that sends a tick's messages back to back wakes the one thread once
    for all of them.

What stays rospy's
    Registration, the master's publisher updates, connecting, the TCPROS handshake and
    its retries (``robust_connect_subscriber``), the framing and queue_size rules
    (``protocol.read_messages``), latching, statistics, and the callbacks (the
    subscriber's ``receive_callback``: every callback of the topic in this process,
    rospy's own /clock one first) are rospy's code, called as rospy calls them. Only
    the loop that waits on the sockets is this module's: once a connection is made,
    it is handed to the shared thread instead of its own ``receive_loop``.

Behaviour
    Callbacks of every topic run one after another on that thread, in the order the
    sockets became readable; a callback that takes long holds the others back (use it
    in nodes whose callbacks are short and wait for no other message). A callback that
    publishes with a synchronous publisher (the odometry's cycle, on its clock) blocks
    when a subscriber of its own has stopped reading and its socket buffer is full:
    then every input of the node waits with it, where before only that callback's
    topic did. A publisher that closes its end ends the connection as rospy's loop
    does (``close``: the subscriber forgets it). A message that does not deserialise
    (any other transport error) hands the connection back to rospy's own loop, which
    reconnects as it always does. Whatever else one connection's read or callback
    raises (also what rospy's callback handler lets through, e.g. SystemExit) ends
    that connection, logged, and the loop reads the others on.

Call :func:`receive_in_one_thread` before ``rospy.init_node`` (so that rospy's /clock
subscription is read the same way).
"""
import os
import selectors
import threading
import time

import rospy
from rospy.impl import tcpros_base, tcpros_pubsub

PRUNE_PERIOD = 1.0   # [s wall] how often sockets closed under the loop are forgotten
_lock = threading.Lock()
_receiver = None


class _Receiver:
    """The loop: adopts connected transports and reads them until shutdown."""

    def __init__(self):
        self._sel = selectors.DefaultSelector()
        self._pending = []
        self._wake_r, self._wake_w = os.pipe()
        os.set_blocking(self._wake_r, False)
        self._sel.register(self._wake_r, selectors.EVENT_READ, None)
        self.connections = 0          # adopted so far (tests, logs)
        self._thread = threading.Thread(name="apf_explorer.receiver", target=self._run,
                                        daemon=True)
        self._thread.start()

    def adopt(self, conn, callback):
        """Read ``conn`` (a connected TCPROSTransport) on this thread from now on; in the
        calling thread by rospy's own loop if this one has ended (after shutdown)."""
        if not self._thread.is_alive():
            return tcpros_base.TCPROSTransport.receive_loop(conn, callback)
        with _lock:
            self._pending.append((conn, callback))
            self.connections += 1
        os.write(self._wake_w, b"x")

    def _take_pending(self):
        try:
            os.read(self._wake_r, 4096)
        except BlockingIOError:
            pass
        with _lock:
            pending, self._pending = self._pending, []
        for conn, callback in pending:
            sock = conn.socket
            if sock is None or conn.done:
                continue
            try:
                # non-blocking: a readiness that is not (a reused descriptor) costs one
                # recv returning nothing, never a wait of the whole loop
                sock.setblocking(False)
                try:
                    self._sel.register(sock, selectors.EVENT_READ, (conn, callback))
                except KeyError:      # its number was a socket closed under the loop
                    self._sel.unregister(sock.fileno())
                    self._sel.register(sock, selectors.EVENT_READ, (conn, callback))
            except (ValueError, OSError):       # closed in between
                continue
            # the handshake's read may have taken the first messages (a latched one)
            self._guarded(self._deliver, conn, callback, self._sel.get_key(sock))

    def _drop(self, key):
        try:
            self._sel.unregister(key.fileobj)
        except (KeyError, ValueError, OSError):
            pass

    def _run(self):
        next_prune = time.monotonic() + PRUNE_PERIOD
        while not rospy.is_shutdown():
            try:
                events = self._sel.select(0.5)
            except (ValueError, OSError):
                events = []
                next_prune = 0.0
            if time.monotonic() >= next_prune:
                self._prune()
                next_prune = time.monotonic() + PRUNE_PERIOD
            for key, _ in events:
                if key.data is None:
                    self._take_pending()
                else:
                    self._guarded(self._read, *key.data, key)
        self._sel.close()

    def _guarded(self, step, conn, callback, key):
        """One connection's read or delivery: whatever it raises (a callback's error
        that rospy's handler does not catch, a close racing with it) ends that
        connection only, never the loop that reads all the others."""
        try:
            step(conn, callback, key)
        except BaseException as err:      # noqa: BLE001 -- the loop must go on
            if key is not None:
                self._drop(key)
            if conn.done or rospy.is_shutdown():
                return
            rospy.logerr("receiver: %s from %s ended: %r" % (conn.name, conn.endpoint_id, err))
            try:
                conn.close()
            except Exception:                 # noqa: BLE001 -- closing what is broken
                pass

    def _prune(self):
        """Forget sockets closed under the loop (rospy closes them at shutdown and when
        a publisher goes away)."""
        for key in list(self._sel.get_map().values()):
            if key.data is None:
                continue
            conn = key.data[0]
            if conn.done or conn.socket is None or key.fileobj.fileno() < 0:
                self._drop(key)

    def _read(self, conn, callback, key):
        if conn.done or conn.socket is None:
            self._drop(key)
            return
        try:
            got = tcpros_base.recv_buff(conn.socket, conn.read_buff, conn.protocol.buff_size)
        except Exception as err:
            self._failed(key, conn, callback, err)
            return
        if got:
            conn.stat_bytes += got
            self._deliver(conn, callback, key)

    def _failed(self, key, conn, callback, err):
        if key is not None:
            self._drop(key)
        if conn.done or conn.protocol is None or conn.read_buff is None:
            return                     # closed by rospy meanwhile (unsubscribed, shutdown)
        if isinstance(err, tcpros_base.TransportTerminated):
            conn.close()            # the publisher closed its end: as receive_loop ends
        else:                                   # what rospy's loop reconnects after
            self._hand_back(conn, callback, err)

    def _deliver(self, conn, callback, key):
        """The whole messages in the connection's buffer to the callback (as rospy's
        receive_once and receive_loop hand them over)."""
        msgs = []
        try:
            if conn.read_buff.tell() >= 4:
                conn.protocol.read_messages(conn.read_buff, msgs, conn.socket)
        except Exception as err:
            self._failed(key, conn, callback, err)
            return
        if not msgs:
            return
        conn.stat_num_msg += len(msgs)
        header = conn.header
        for m in msgs:
            m._connection_header = header
        if conn.is_latched:
            conn.latch = msgs[-1]
        if not conn.done and not rospy.is_shutdown():
            callback(msgs, conn)

    @staticmethod
    def _hand_back(conn, callback, err):
        rospy.logwarn("receiver: %s from %s: %s; rospy's own loop reconnects it"
                      % (conn.name, conn.endpoint_id, err))
        try:
            if conn.socket is not None:
                conn.socket.close()
        except OSError:
            pass
        conn.socket = None          # receive_loop then reconnects to the same address
        conn.read_buff.seek(0)      # with an empty buffer: the new handshake is read
        conn.read_buff.truncate(0)  # from the start, not after the old stream's rest
        thread = threading.Thread(name=conn.name, target=tcpros_base.TCPROSTransport
                                  .receive_loop, args=(conn, callback), daemon=True)
        thread.start()


_rospy_connect = tcpros_pubsub.robust_connect_subscriber


def _connect_then_adopt(conn, dest_addr, dest_port, pub_uri, receive_cb, resolved_topic_name):
    """rospy's robust_connect_subscriber, whose last step (the connection's own
    receive_loop) is replaced by handing the connection to the shared thread."""
    receiver = _receiver
    if receiver is None:
        return _rospy_connect(conn, dest_addr, dest_port, pub_uri, receive_cb,
                              resolved_topic_name)
    conn.receive_loop = lambda callback: receiver.adopt(conn, callback)
    return _rospy_connect(conn, dest_addr, dest_port, pub_uri, receive_cb,
                          resolved_topic_name)


def receive_in_one_thread():
    """From now on every subscriber connection of this process is read by one shared
    thread (idempotent). Returns the receiver (its ``connections`` counts adoptions)."""
    global _receiver
    with _lock:
        if _receiver is None:
            _receiver = _Receiver()
            tcpros_pubsub.robust_connect_subscriber = _connect_then_adopt
        return _receiver
