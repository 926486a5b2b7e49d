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

    threads = [threading.Thread(target=guarded(t)) for t in targets]
    for th in threads:
        th.start()
    for th in threads:
        th.join(timeout=timeout)
    assert not any(th.is_alive() for th in threads), "a thread did not finish"
    if errors:
        raise errors[0]


@pytest.mark.parametrize("ratio", [0.25, 0.1, 1.0, 2.0, 1 / 3])
def test_learner_never_exceeds_ratio(ratio):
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
    th = threading.Thread(target=lambda: got.append(limiter.acquire_sgd_step(timeout=5)))
    th.start()
    time.sleep(0.05)
    assert not got  # waiting
    limiter.add_env_steps(2)
    th.join(timeout=5)
    assert got == [True] and limiter.sgd_steps == 1


def test_close_wakes_waiters():
    limiter = RateLimiter(sgd_per_env_step=0.5, min_replay_steps=0)
    got = []
    th = threading.Thread(target=lambda: got.append(limiter.acquire_sgd_step()))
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
