"""Fixtures of the tests under test/: ROS domain IDs, claimed when a test runs.

The IDs come from the one allocator, ``sm_launch.domains`` (bringup and the benchmarks
claim from it too). Nothing is claimed at import or collection, so ``pytest -k one_test`` holds only
the IDs that test uses. What a module's tests claim is released when the module ends, not when
each test ends: the tests of one module never share an ID, so a process that one test is still
stopping cannot reach the next.
"""

import pytest

from sm_launch import domains


class DomainPool:
    """Claims of one test module, released together by :meth:`release_all`."""

    def __init__(self):
        self.claims = []   # (first id, count)

    def claim(self, count=1):
        """The first of ``count`` consecutive IDs, held until the module ends."""
        base = domains.claim(count)
        self.claims.append((base, count))
        return base

    def release_all(self):
        for base, count in self.claims:
            domains.release(base, count)
        self.claims.clear()


@pytest.fixture(scope='module')
def domain_pool():
    """The module's :class:`DomainPool`: created when its first test asks for a domain."""
    pool = DomainPool()
    yield pool
    pool.release_all()


@pytest.fixture
def ros_domain(domain_pool):
    """A ROS domain ID of this test's own."""
    return domain_pool.claim()


@pytest.fixture(scope='module')
def module_ros_domain(domain_pool):
    """One ROS domain ID for the whole module: for module-scoped fixtures (one recorded run, one node for
    every test) and for modules whose tests share their processes' domain."""
    return domain_pool.claim()
