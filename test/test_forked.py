"""
forked(): independent pieces on forked processes give what they give in one (issue 28).

The identification's fits themselves are compared bit for bit in test_identification
(test_the_fits_on_a_process_per_core_are_the_fits_in_one).
"""
import os
import time

import numpy as np
import pytest

from torque_calib_ros.core import forked
from torque_calib_ros.core.errors import InputError


def test_a_closure_on_forks_gives_what_it_gives_here_in_order():
    table = np.random.default_rng(1).normal(size=(40, 7))
    pids = []

    def work(k):
        pids.append(os.getpid())          # in a fork: the parent's list is not touched
        return table[k::7].sum(axis=0), os.getpid()

    pieces = forked.forked(work, range(7), workers=2)
    first = next(pieces)                  # one result while the others are computed
    assert forked._WORK is work
    forks = [first] + list(pieces)
    assert pids == [] and len(forks) == 7
    assert {pid for _, pid in forks} - {os.getpid()}, 'nothing ran in another process'
    here = list(forked.forked(work, range(7)))
    assert all(np.array_equal(a, b) for (a, _), (b, _) in zip(forks, here))
    assert {pid for _, pid in here} == {os.getpid()}
    assert forked._WORK is None


def test_an_error_in_a_fork_is_raised_to_the_caller():
    def work(k):
        if k == 3:
            raise InputError(f'piece {k} refused')
        return k

    with pytest.raises(InputError, match='piece 3 refused'):
        list(forked.forked(work, range(5), workers=2))

    def slow(k):
        if k == 0:
            raise InputError('the first piece refused')
        time.sleep(0.5)
        return k

    # The pieces not started when the error comes are dropped, not run first (2.5 s).
    start = time.monotonic()
    with pytest.raises(InputError, match='the first piece refused'):
        list(forked.forked(slow, range(11), workers=2))
    assert time.monotonic() - start < 2.0
    assert forked._WORK is None
    assert list(forked.forked(work, [], workers=None)) == []


def test_a_worker_that_dies_leaves_its_pieces_to_this_process():
    parent = os.getpid()

    def work(k):
        if k == 2 and os.getpid() != parent:
            os._exit(9)          # as the out-of-memory killer would end it
        return k * k, os.getpid()

    results = list(forked.forked(work, range(6), workers=2))
    assert [r for r, _ in results] == [k * k for k in range(6)]
    assert results[2][1] == parent      # the piece whose worker died ran here
    assert forked._WORK is None
