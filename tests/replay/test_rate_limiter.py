"""Rate limiter arithmetic: the learner never exceeds ratio × env steps; actors never block by default."""

import threading
import time

import pytest

from wildwalk.replay import RateLimiter


def run_threads(*targets, timeout=30.0):
    """Run ``targets`` in threads and fail the test on any of their exceptions (a failed assert inside a thread
    would otherwise only print a warning) or on a thread still running after ``timeout``."""
    errors = []

    def guarded(fn):
        def run():
            try:
                fn()
            except BaseException as e:  # noqa: BLE001 - re-raised in the test's thread below
                errors.append(e)
        return run

    threads = [threading.Thread(target=guarded(t), daemon=True) for t in targets]  # a hung one cannot block exit
    for th in threads:
        th.start()
    for th in threads:
        th.join(timeout=timeout)
    assert not any(th.is_alive() for th in threads), "a thread did not finish"
    if errors:
        raise errors[0]


@pytest.mark.parametrize("ratio", [0.25, 0.1, 1.0, 2.0, 1 / 3, 0.05, 0.01])
def test_learner_never_exceeds_ratio(ratio):
    """Exactly floor(ratio × env steps) steps, for every ratio a run uses — small ones too: 0.01 catches the exact
    fraction's denominator bound mangled (``10 ** 6`` → ``10 * 6`` would turn 0.01 into 1/60)."""
    limiter = RateLimiter(sgd_per_env_step=ratio, min_replay_steps=10)
    for env_steps in range(0, 200, 7):
        while limiter.acquire_sgd_step(timeout=0):
            pass
        # exactly the entitled number of steps, no more, no less
        expected = 0 if limiter.env_steps < 10 else int(round(ratio * limiter.env_steps, 9) // 1)
        assert limiter.sgd_steps == expected
        assert limiter.sgd_steps <= ratio * limiter.env_steps + 1e-9
        limiter.add_env_steps(7)


def test_min_replay_size_blocks_learner():
    limiter = RateLimiter(sgd_per_env_step=1.0, min_replay_steps=100)
    limiter.add_env_steps(99)
    assert not limiter.acquire_sgd_step(timeout=0)
    limiter.add_env_steps(1)
    assert limiter.acquire_sgd_step(timeout=0)


def test_actors_never_block_by_default():
    limiter = RateLimiter(sgd_per_env_step=0.25, min_replay_steps=0)
    for _ in range(1000):
        assert limiter.wait_for_actor(timeout=0)  # the learner has taken no steps at all
        limiter.add_env_steps(100)
    assert limiter.env_steps == 100_000 and limiter.sgd_steps == 0


def test_actors_wait_mode_makes_ratio_exact_with_threads():
    limiter = RateLimiter(sgd_per_env_step=0.25, min_replay_steps=40, actors_wait=True)
    episode_len, episodes = 20, 30
    ratios_at_episode_start = []

    def actor():
        for _ in range(episodes):
            assert limiter.wait_for_actor(timeout=10)
            if limiter.env_steps >= 40:
                ratios_at_episode_start.append(limiter.sgd_steps / limiter.env_steps)
            limiter.add_env_steps(episode_len)
        limiter.close()

    def learner():
        while limiter.acquire_sgd_step(timeout=10):
            time.sleep(0.0002)  # a slow learner: the actor must wait for it

    run_threads(actor, learner)
    assert ratios_at_episode_start and all(r == 0.25 for r in ratios_at_episode_start)


def test_learner_blocks_until_actor_inserts_then_wakes():
    limiter = RateLimiter(sgd_per_env_step=0.5, min_replay_steps=0)
    got = []
    th = threading.Thread(target=lambda: got.append(limiter.acquire_sgd_step(timeout=5)), daemon=True)
    th.start()
    time.sleep(0.05)
    assert not got  # waiting
    limiter.add_env_steps(2)
    th.join(timeout=5)
    assert got == [True] and limiter.sgd_steps == 1


def test_close_wakes_waiters():
    limiter = RateLimiter(sgd_per_env_step=0.5, min_replay_steps=0)
    got = []
    th = threading.Thread(target=lambda: got.append(limiter.acquire_sgd_step()), daemon=True)
    th.start()
    time.sleep(0.05)
    limiter.close()
    th.join(timeout=5)
    assert got == [False]


def test_bad_ratio_refused():
    with pytest.raises(ValueError):
        RateLimiter(sgd_per_env_step=0)


def test_chunked_grants_never_exceed_what_is_owed():
    lim = RateLimiter(sgd_per_env_step=0.5, min_replay_steps=10)
    lim.add_env_steps(25)  # owed: floor(12.5) = 12
    assert lim.acquire_sgd_steps(8, timeout=0.1) == 8
    assert lim.acquire_sgd_steps(8, timeout=0.1) == 4  # only the remainder
    assert lim.acquire_sgd_steps(8, timeout=0.05) == 0  # nothing owed: times out, grants nothing
    assert lim.sgd_steps == 12
    lim.close()
    assert lim.acquire_sgd_steps(8, timeout=0.05) == 0


def test_a_waiting_side_wakes_when_the_other_side_moves_not_at_its_timeout():
    """The learner waiting for env steps wakes as soon as they are inserted, and an actor waiting for the learner
    (``actors_wait``) as soon as the owed steps are taken — within a second, while each waits with a 30 s timeout.
    Mutations killed: a notification dropped, the waits' predicates broken (a lambda returning None waits out the
    timeout)."""
    limiter = RateLimiter(sgd_per_env_step=0.5, min_replay_steps=0, actors_wait=True)
    woke = {}

    def learner():
        start = time.monotonic()
        assert limiter.acquire_sgd_step(timeout=30)
        woke["learner"] = time.monotonic() - start

    run_threads(learner, lambda: (time.sleep(0.1), limiter.add_env_steps(2)), timeout=30)
    assert woke["learner"] < 1.0 and limiter.sgd_steps == 1

    limiter.add_env_steps(4)  # the learner now owes 2 steps: an actor must wait for them

    def actor():
        start = time.monotonic()
        assert limiter.wait_for_actor(timeout=30)
        woke["actor"] = time.monotonic() - start
        assert limiter.sgd_steps == 3  # released only once the learner has caught up

    def late_learner():
        time.sleep(0.1)
        assert limiter.acquire_sgd_steps(8, timeout=1) == 2

    run_threads(actor, late_learner, timeout=30)
    assert 0.05 < woke["actor"] < 1.0


def test_a_closed_limiter_blocks_nobody_and_grants_nothing():
    """After ``close`` (shutdown), an actor that would have to wait returns False at once, and the learner gets no
    step even where it is owed some. Mutations killed: ``close`` not setting the flag, ``closed`` not reporting it,
    ``bool(ok) and not closed`` → ``or``, the grant functions' ``not ok or closed`` → ``and``."""
    limiter = RateLimiter(sgd_per_env_step=1.0, min_replay_steps=0, actors_wait=True)
    limiter.add_env_steps(10)  # 10 steps owed: an actor would wait, a learner would get them
    assert not limiter.closed
    limiter.close()
    assert limiter.closed
    start = time.monotonic()
    assert limiter.wait_for_actor(timeout=5) is False
    assert limiter.acquire_sgd_step(timeout=5) is False
    assert limiter.acquire_sgd_steps(4, timeout=5) == 0
    assert time.monotonic() - start < 1.0  # none of them waited for its timeout
    assert limiter.sgd_steps == 0 and limiter.env_steps == 10


def test_a_limiter_restored_from_its_state_continues_exactly():
    """``state_dict`` holds the two counters under the constructor's own keywords: a limiter built from it grants
    exactly what the original would have. Mutations killed: the keys misspelt, the counters' start values (0 → 1)
    or their restored values ignored."""
    limiter = RateLimiter(sgd_per_env_step=0.25, min_replay_steps=8)
    limiter.add_env_steps(30)
    assert limiter.acquire_sgd_steps(5, timeout=0) == 5
    state = limiter.state_dict()
    assert state == {"env_steps": 30, "sgd_steps": 5}
    resumed = RateLimiter(sgd_per_env_step=0.25, min_replay_steps=8, **state)
    assert (resumed.env_steps, resumed.sgd_steps) == (30, 5)
    assert resumed.acquire_sgd_steps(10, timeout=0) == 2  # floor(0.25 × 30) = 7 owed in all, 5 taken
    fresh = RateLimiter(sgd_per_env_step=0.25, min_replay_steps=8)
    assert (fresh.env_steps, fresh.sgd_steps) == (0, 0) and fresh.state_dict() == {"env_steps": 0, "sgd_steps": 0}
