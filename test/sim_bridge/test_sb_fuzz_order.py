"""The fuzzer's parameter requests reach every node early: a short run still covers all."""
from sim_bridge.tools.fuzz_surface import round_robin


def test_round_robin_reaches_every_node_within_the_first_turn():
    per_node = {'/plant': ['p1', 'p2', 'p3'], '/r1/a': ['a1'], '/r2/b': ['b1', 'b2']}
    queue = round_robin(per_node)
    first_sent = [queue.pop() for _ in range(3)]   # the fuzzer pops from the end
    assert sorted(first_sent) == ['a1', 'b1', 'p1']
    rest = [queue.pop() for _ in range(len(queue))]
    assert rest == ['p2', 'b2', 'p3']


def test_round_robin_of_nothing_is_empty():
    assert round_robin({}) == []
