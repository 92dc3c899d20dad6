"""MessageClock tells a restarted source from a late message."""

import pytest

from legged_terrain.stamps import MessageClock, order_problem, restart_text

S = 1_000_000_000


def test_in_order_and_late_stamps_are_no_restart():
    clock = MessageClock(jump_back_s=1.0)
    assert not clock.observe(5 * S)
    assert not clock.observe(6 * S)
    assert not clock.observe(6 * S - S // 2)   # half a second late: a late message
    assert clock.now_ns == 6 * S                # a late stamp does not move "now" back
    assert not clock.observe(5 * S)            # exactly the threshold behind: still late
    assert clock.restarts == 0


def test_a_jump_back_beyond_the_threshold_is_a_restart_and_time_starts_again():
    clock = MessageClock(jump_back_s=1.0)
    clock.observe(10 * S)
    assert clock.observe(S)
    assert (clock.restarts, clock.now_ns, clock.last_jump_ns) == (1, S, 9 * S)
    assert not clock.observe(2 * S)            # the new run goes on normally
    assert 'jumped back 9.000 s on /x' in restart_text(clock, '/x')


@pytest.mark.parametrize('bad', [0.0, -1.0, float('nan')])
def test_invalid_threshold_is_refused(bad):
    with pytest.raises(ValueError, match='jump_back_s'):
        MessageClock(bad)


def test_order_problem_names_duplicates_and_older_stamps():
    assert order_problem(5, 4) == ''
    assert order_problem(5, 5) == 'duplicate'
    assert order_problem(4, 5) == 'stamp_backwards'
    assert order_problem(0, -1) == ''   # the first stamp of a stream
    assert order_problem(-3, -1) == 'negative_stamp'  # a clock before 1970
