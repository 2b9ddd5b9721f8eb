"""formation_base.stamps: exact stamps, pairing by stamp, the same answer for a repeat."""
import pytest

from formation_base.stamps import LastAnswer, StampPairer, ns_to_stamp, period_to_ns, \
    stamp_to_ns


class _Publisher:
    def __init__(self):
        self.sent = []

    def publish(self, message):
        self.sent.append(message)


def test_stamps_round_trip_exactly():
    for ns in (0, 1, 25_000_000, 3_000_000_001, 2**62 + 7):
        assert stamp_to_ns(ns_to_stamp(ns)) == ns
    assert period_to_ns(0.025) == 25_000_000
    with pytest.raises(ValueError):
        period_to_ns(1e-10)


def test_pairer_completes_each_stamp_once_and_drops_older_ones():
    pairer = StampPairer(('a', 'b'))
    assert pairer.add('a', 10, 'a10') is None
    assert pairer.add('b', 10, 'b10') == {'a': 'a10', 'b': 'b10'}
    assert pairer.add('a', 10, 'again') is None and pairer.add('b', 10, 'again') is None
    assert pairer.add('b', 5, 'old') is None
    assert pairer.last_completed_ns == 10


def test_last_answer_sends_the_same_messages_for_the_last_stamp_only():
    cmd, diag = _Publisher(), _Publisher()
    answer = LastAnswer()
    assert not answer.resend(0)                 # nothing answered yet
    answer.publish(10, (cmd, 'cmd10'), (diag, 'diag10'))
    answer.publish(20, (cmd, 'cmd20'), (diag, 'diag20'))
    assert not answer.resend(10)                # older: nothing
    assert not answer.resend(30)                # not answered yet: nothing
    assert answer.resend(20)
    assert cmd.sent == ['cmd10', 'cmd20', 'cmd20'] and diag.sent == ['diag10', 'diag20',
                                                                       'diag20']
    assert cmd.sent[1] is cmd.sent[2]           # the very same message object


def test_a_message_published_also_is_part_of_the_answer_sent_again():
    cmd, diag = _Publisher(), _Publisher()
    answer = LastAnswer()
    answer.publish(10, (cmd, 'cmd10'))
    answer.publish_also(diag, 'diag10')         # built after the command went out
    answer.publish(20, (cmd, 'cmd20'))
    answer.publish_also(diag, 'diag20')
    assert answer.resend(20)
    assert cmd.sent == ['cmd10', 'cmd20', 'cmd20'] and diag.sent == ['diag10', 'diag20',
                                                                       'diag20']


def test_a_message_built_for_an_earlier_answer_is_published_but_not_sent_again():
    cmd, diag = _Publisher(), _Publisher()
    answer = LastAnswer()
    answer.publish(10, (cmd, 'cmd10'))
    answer.publish_also(diag, 'diag10', stamp_ns=10)     # its own answer: kept
    answer.publish(20, (cmd, 'cmd20'))
    answer.publish_also(diag, 'late10', stamp_ns=10)     # built after 20 went out
    assert diag.sent == ['diag10', 'late10']
    assert answer.resend(20)
    assert cmd.sent == ['cmd10', 'cmd20', 'cmd20'] and diag.sent == ['diag10', 'late10']
