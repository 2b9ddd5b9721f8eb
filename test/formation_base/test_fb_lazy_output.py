"""formation_base.lazy_output: built only once someone listens; a late joiner gets the
history DDS would have kept, then every message."""
import pytest

from formation_base.lazy_output import LazyOutput
from formation_base.stamps import LastAnswer


class _Publisher:
    """A publisher whose matched count the test sets."""

    def __init__(self):
        self.sent = []
        self.matched = 0

    def publish(self, message):
        self.sent.append(message)

    def get_subscription_count(self):
        return self.matched


class _Builder:
    def __init__(self):
        self.built = []

    def __call__(self, snapshot):
        self.built.append(snapshot)
        return f'msg{snapshot}'


def test_nothing_is_built_while_nobody_listens():
    pub, build = _Publisher(), _Builder()
    out = LazyOutput(pub, build, depth=3)
    for k in range(10):
        out.publish(k)
    assert build.built == [] and pub.sent == []
    assert out.pending == 3 and not out.heard


def test_the_first_subscriber_gets_the_last_depth_snapshots_in_order_then_each_one():
    pub, build = _Publisher(), _Builder()
    out = LazyOutput(pub, build, depth=3)
    for k in range(10):
        out.publish(k)
    pub.matched = 1
    out.publish(10)
    assert pub.sent == ['msg7', 'msg8', 'msg9', 'msg10']
    assert out.pending == 0 and out.heard
    out.publish(11)
    assert pub.sent[-1] == 'msg11' and len(pub.sent) == 5


def test_once_heard_every_message_goes_out_even_when_the_subscriber_leaves():
    # DDS's own history stays continuous for whoever joins later
    pub, build = _Publisher(), _Builder()
    out = LazyOutput(pub, build, depth=3)
    pub.matched = 1
    out.publish(0)
    pub.matched = 0
    out.publish(1)
    out.publish(2)
    assert pub.sent == ['msg0', 'msg1', 'msg2'] and out.pending == 0


def test_a_resent_answer_goes_out_again_once_heard_and_is_kept_again_before():
    # LastAnswer sends the same (output, snapshot) again for a repeated input: as a
    # plain publisher would have put it in DDS's history twice
    pub, build = _Publisher(), _Builder()
    out = LazyOutput(pub, build, depth=5)
    answer = LastAnswer()
    answer.publish(10)
    answer.publish_also(out, 'a', 10)
    assert answer.resend(10)
    assert out.pending == 2
    pub.matched = 1
    assert answer.resend(10)
    assert pub.sent == ['msga', 'msga', 'msga']


def test_depth_must_be_positive():
    with pytest.raises(ValueError, match='depth'):
        LazyOutput(_Publisher(), _Builder(), depth=0)
