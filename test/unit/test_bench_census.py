"""bench/census's counting (apf_explorer.bench.census) without a master: one count per
connection from the nodes' getBusStats/getBusInfo answers, the subscriber's where it
reports one, rates over the window, per-node sums."""
from apf_explorer.bench import census

NAMES = {'http://h:1/': '/sim', 'http://h:2/': '/odometry', 'http://h:3/': '/rsp'}


def name_of(peer):
    return NAMES.get(peer, peer)


def answers(n_odom_sim, n_enc_odo, n_js_rsp):
    """The sim publishes /diff_wheels/vel (to odometry) and /joint_states (to rsp, which
    does not report), and reads /odom from the odometry."""
    sim_stats = [[['/diff_wheels/vel', 0, [[1, 0, n_enc_odo + 3, True]]],
                  ['/joint_states', 0, [[2, 0, n_js_rsp, True]]]],
                 [['/odom', [[3, 0, n_odom_sim, -1, True]]]], []]
    sim_info = [[1, '/odometry', 'o', 'TCPROS', '/diff_wheels/vel', True, ''],
                [2, '/rsp', 'o', 'TCPROS', '/joint_states', True, ''],
                [3, 'http://h:2/', 'i', 'TCPROS', '/odom', True, '']]
    odo_stats = [[['/odom', 0, [[7, 0, n_odom_sim, True]]]],
                 [['/diff_wheels/vel', [[8, 0, n_enc_odo, -1, True]]]], []]
    odo_info = [[7, '/sim', 'o', 'TCPROS', '/odom', True, ''],
                [8, 'http://h:1/', 'i', 'TCPROS', '/diff_wheels/vel', True, '']]
    counts = list(census.connection_counts('/sim', sim_stats, sim_info, name_of).items())
    counts += list(census.connection_counts('/odometry', odo_stats, odo_info,
                                            name_of).items())
    return census.merge(counts)


def test_one_count_per_connection_the_subscribers_first():
    snap = answers(100, 200, 50)
    assert snap == {('/diff_wheels/vel', '/sim', '/odometry'): 200,     # the reader's
                    ('/joint_states', '/sim', '/rsp'): 50,               # the sender's
                    ('/odom', '/odometry', '/sim'): 100}


def test_rates_over_the_window_and_per_node_sums():
    before, after = answers(100, 200, 50), answers(300, 600, 70)
    rows = census.rates(before, after, 2.0)
    assert rows[0] == (200.0, '/diff_wheels/vel', '/sim', '/odometry')
    assert [r[0] for r in rows] == [200.0, 100.0, 10.0]
    received, sent = census.per_node(rows)
    assert received == {'/odometry': 200.0, '/sim': 100.0, '/rsp': 10.0}
    assert sent == {'/sim': 210.0, '/odometry': 100.0}
    # the benchmark's own node is left out; a connection made in the window too
    after[('/clock', '/sim', '/apf_census')] = 40
    rows = census.rates(before, after, 2.0, exclude=('/rsp',))
    assert [r[1] for r in rows] == ['/diff_wheels/vel', '/odom']
    text = census.format_census(rows, 2.0, 1.0, 1.0)
    assert '300 messages per simulated second' in text and '/sim -> /odometry' in text


def test_connections_bench_judges_silent_subscribers_and_an_early_wait():
    from apf_explorer.bench import connections
    ok = {'/clock': [5, 5], '/scan': [3, 4]}
    assert connections.judge(ok, 0.01, 0.0) == []
    bad = connections.judge({'/clock': [5, 5], '/scan': [3, 0]}, 0.01, 0.0)
    assert bad == ['/scan (subscriber 1): no message']
    early = connections.judge({'/clock': [0, 0]}, None, 7.5)
    assert len(early) == 3 and 'time was 7.50 s' in early[-1]
