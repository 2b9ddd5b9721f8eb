"""CollectorHold: Python's cyclic garbage collector off while a real-time plant steps."""
import gc
import weakref

import pytest

from sim_bridge.plant.gc_hold import CollectorHold


class _Cycle:
    def __init__(self):
        self.me = self        # unreachable once dropped: only the collector frees it


@pytest.fixture
def collector_on():
    was = gc.isenabled()
    gc.enable()
    yield
    gc.unfreeze()
    (gc.enable if was else gc.disable)()


def test_hold_turns_collection_off_and_release_restores_it(collector_on):
    hold = CollectorHold()
    hold.hold()
    assert hold.held and not gc.isenabled()
    assert gc.get_freeze_count() > 0          # start-up's objects are left alone
    hold.hold()                               # idempotent
    line = hold.release()
    assert gc.isenabled() and gc.get_freeze_count() == 0 and not hold.held
    assert line.startswith('garbage collector held off for ') and 'found 0 unreachable' in line
    assert hold.release() is None             # nothing held: nothing to say


def test_cycles_made_while_held_live_until_release_which_counts_them(collector_on):
    hold = CollectorHold()
    hold.hold()
    refs = []
    for _ in range(2000):                     # far past gen 0's threshold of 700
        cycle = _Cycle()
        refs.append(weakref.ref(cycle))
        del cycle
    assert all(r() is not None for r in refs)  # no collection ran while held
    line = hold.release()
    assert all(r() is None for r in refs)
    found = int(line.split(' found ')[1].split()[0])
    assert found >= 2000                      # each cycle: the object and its __dict__


def test_garbage_from_before_the_hold_is_not_counted_as_made_while_held(collector_on):
    before = [weakref.ref(_Cycle()) for _ in range(50)]
    hold = CollectorHold()
    hold.hold()
    assert all(r() is None for r in before)   # collected when the hold began
    assert 'found 0 unreachable' in hold.release()


def test_a_collector_that_was_off_stays_off():
    was = gc.isenabled()
    gc.disable()
    try:
        hold = CollectorHold()
        hold.hold()
        hold.release()
        assert not gc.isenabled()
    finally:
        gc.unfreeze()
        (gc.enable if was else gc.disable)()


def test_the_plant_parameter_is_read_and_checked():
    from sim_bridge.plant import config as pc
    assert pc.build_config({'robots': ['r1']}).settings.hold_gc is True
    assert pc.build_config({'robots': ['r1'],
                            'realtime_hold_gc': False}).settings.hold_gc is False
    with pytest.raises(pc.ConfigError, match='realtime_hold_gc'):
        pc.build_config({'robots': ['r1'], 'realtime_hold_gc': 'yes'})
