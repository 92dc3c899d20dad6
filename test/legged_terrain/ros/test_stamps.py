"""MessageClock tells a restarted source from a late message."""

import pytest

from legged_terrain.ros.stamps import (
    FUTURE_STAMP,
    RESTART,
    MessageClock,
    order_problem,
    restart_text,
)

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
    with pytest.raises(ValueError, match='jump_forward_s'):
        MessageClock(1.0, bad)


def test_one_stamp_far_ahead_is_a_glitch_and_the_stream_goes_on():
    clock = MessageClock(jump_back_s=1.0, jump_forward_s=60.0)
    assert clock.observe(5 * S) == ''
    assert clock.observe((2**31 - 1) * S) == FUTURE_STAMP    # the latest stamp there is
    assert clock.now_ns == 5 * S                               # "now" did not move
    assert clock.observe(5 * S + 1) == ''                      # the stream goes on
    assert (clock.restarts, clock.doubted_ns) == (0, None)
    assert clock.observe(65 * S) == ''                          # 60 s ahead: still the stream
    assert clock.observe(200 * S) == FUTURE_STAMP
    assert clock.observe(300 * S) == FUTURE_STAMP               # not near the first: in doubt


def test_two_stamps_far_ahead_and_near_each_other_are_a_restart():
    clock = MessageClock(jump_back_s=1.0, jump_forward_s=60.0)
    clock.observe(5 * S)
    assert clock.observe(1000 * S) == FUTURE_STAMP              # dropped by the node
    assert clock.observe(1000 * S + S // 2) == RESTART          # confirmed: a new session
    assert (clock.restarts, clock.now_ns) == (1, 1000 * S + S // 2)
    assert 'jumped forward 995.500 s on /x' in restart_text(clock, '/x')
    assert clock.observe(1001 * S) == ''


def test_the_same_far_stamp_on_every_topic_of_a_tick_confirms_nothing():
    clock = MessageClock(jump_back_s=1.0, jump_forward_s=60.0)
    clock.observe(5 * S)
    far = (2**31 - 1) * S
    assert [clock.observe(far), clock.observe(far)] == [FUTURE_STAMP, FUTURE_STAMP]
    assert clock.observe(far - S // 2) == FUTURE_STAMP          # earlier than the doubt
    assert clock.observe(5 * S + 2) == '' and clock.restarts == 0


def test_a_negative_stamp_changes_nothing():
    clock = MessageClock(jump_back_s=1.0)
    clock.observe(5 * S)
    assert clock.observe(-2**31 * S) == ''                     # the node drops it itself
    assert (clock.now_ns, clock.restarts) == (5 * S, 0)


def test_order_problem_names_duplicates_and_older_stamps():
    assert order_problem(5, 4) == ''
    assert order_problem(5, 5) == 'duplicate'
    assert order_problem(4, 5) == 'stamp_backwards'
    assert order_problem(0, -1) == ''   # the first stamp of a stream
    assert order_problem(-3, -1) == 'negative_stamp'  # a clock before 1970


# -- the batch forms answer what the per-message ones answer -------------------------------

def _random_stamps(rng, n: int, restart: bool, glitch: bool = False) -> list[int]:
    """Stamps a little out of order at times, jumping back by more than 1 s when asked, and
    with one stamp 100 s ahead (a glitch) when asked."""
    now, out = 3 * S, []
    for i in range(n):
        now += int(rng.integers(1, 3)) * 500_000
        stamp = now - (int(rng.integers(0, 900)) * 1_000_000 if rng.random() < 0.05 else 0)
        if restart and i == n // 2:
            now = stamp = S // 2
        if glitch and i == n // 3:
            stamp = now + 100 * S
        out.append(stamp)
    return out


@pytest.mark.parametrize('seed', range(20))
def test_observe_batch_predicts_observe_one_by_one(seed):
    import numpy as np

    rng = np.random.default_rng(seed)
    restart = seed % 2 == 1
    stamps = _random_stamps(rng, 200, restart, glitch=seed % 3 == 0)
    clock = MessageClock(jump_back_s=1.0)
    if seed % 4 >= 2:
        clock.observe(stamps[0] + 200_000_000)   # a clock that has seen newer stamps
    before = (clock.now_ns, clock.restarts)
    predicted = clock.observe_batch(np.asarray(stamps, dtype=np.int64))
    assert (clock.now_ns, clock.restarts) == before   # nothing changed
    verdicts = [clock.observe(s) for s in stamps]     # '' unless a restart or a glitch
    if any(verdicts):
        assert predicted is None
    else:
        assert predicted == clock.now_ns
    fresh = MessageClock(jump_back_s=1.0)
    assert fresh.observe_batch(np.zeros(0, dtype=np.int64)) is None   # nothing seen yet


def test_in_order_batch_is_order_problem_of_every_stamp():
    import numpy as np

    from legged_terrain.ros.stamps import in_order_batch

    cases = [([5, 6, 7], 4, True), ([5, 6, 7], 5, False), ([5, 5, 7], 4, False),
             ([5, 4, 7], 0, False), ([-1, 2], -5, False), ([0], -1, True), ([], 9, True)]
    for stamps, last, ok in cases:
        expected = True
        previous = last
        for stamp in stamps:
            if order_problem(stamp, previous):
                expected = False
            previous = stamp
        assert expected == ok
        assert in_order_batch(np.asarray(stamps, dtype=np.int64), last) == ok, stamps


def test_seconds_batch_is_python_int_division_bit_for_bit():
    import numpy as np

    from legged_terrain.ros.stamps import NS_PER_S, seconds_batch

    rng = np.random.default_rng(3)
    small = rng.integers(0, 1 << 53, 5000)          # exact as doubles: the fast path
    large = rng.integers(1 << 53, 1 << 62, 5000)    # epoch stamps in ns: the exact path
    for stamps in (small, large, np.concatenate([small[:3], large[:3]])):
        expected = np.array([int(ns) / NS_PER_S for ns in stamps.tolist()])
        assert (seconds_batch(stamps).view(np.int64) == expected.view(np.int64)).all()
