"""Waits of the tests: spin an executor until a condition holds, bounded by a deadline that only
reports that nothing happened."""

import time

#: Generous: on a loaded 2-core machine a Python process with rclpy takes seconds to start.
START_TIMEOUT = 60.0


def spin_until(executor, condition, timeout=START_TIMEOUT, what='condition'):
    """Spin ``executor`` until ``condition()`` holds; ``TimeoutError`` naming ``what`` after ``timeout`` s."""
    deadline = time.monotonic() + timeout
    while not condition():
        if time.monotonic() > deadline:
            raise TimeoutError(f'{what} not reached within {timeout:.0f} s')
        executor.spin_once(timeout_sec=0.01)


def spin_until_progress(executor, condition, timeout, what, progress=None, spin_timeout=0.01):
    """Spin ``executor`` until ``condition()``; AssertionError after ``timeout`` s, or with ``progress`` (a
    function) after ``timeout`` s in which ``progress()`` did not change: a slow run that advances is never
    cut off by a total."""
    seen = progress() if progress else None
    deadline = time.monotonic() + timeout
    while not condition():
        if progress is not None and progress() != seen:
            seen, deadline = progress(), time.monotonic() + timeout
        elif time.monotonic() > deadline:
            raise AssertionError(f'{"no progress" if progress else "timed out"} after {timeout} s waiting for {what}')
        executor.spin_once(timeout_sec=spin_timeout)


def matched(publishers=(), subscriptions=()):
    """A condition: every publisher has a subscriber and every subscription a publisher (matched, not just seen)."""
    return lambda: (all(p.get_subscription_count() >= 1 for p in publishers)
                    and all(s.get_publisher_count() >= 1 for s in subscriptions))
