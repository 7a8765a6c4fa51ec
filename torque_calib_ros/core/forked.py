"""
Independent pieces of one command's work on a forked process per core: the same numbers.

`identify` fits every candidate model on two parts of the run, then the Coulomb widths and
the chosen terms: 16 independent fits of two Levenberg-Marquardt passes each, about 80 % of
its time. MINPACK's solver calls back into Python at every step and so holds the GIL:
threads would run one fit at a time. Processes forked from the caller share what it built
(the regressor's rows: copy-on-write) and send back each piece's result. A piece is a pure
function of its job, so running it elsewhere changes when it runs, never what it gives
(test_forked, test_identification). (`fit`'s five held-out folds were tried too: 1.8-2.1
s -> 1.5-1.7 s of a 9-10 s fit of 100 000 samples, their estimates already on two threads;
left in one process.)

A fork copies only the calling thread: in a process with other threads running (a node's
executor, DDS) a lock one of them holds would never be released in the copy. So the core's
functions run their pieces in their own process unless told otherwise (workers=1, what a
node gets: its work then also leaves the other core to the node's callbacks), and the
offline commands, processes of one thread, ask for a process per core (workers=cores()).
"""
import os

_WORK = None   # the forked workers' function: set in the parent just before the fork


def _run(job):
    return _WORK(job)


def cores():
    """Return the cores this process may run on."""
    return len(os.sched_getaffinity(0))


def forked(work, jobs, workers=1):
    """
    Yield work(job) of each job in order, each when ready, on up to `workers` forked processes.

    work may be any callable (a closure too: the workers are forks, nothing of it is
    pickled); the jobs and the results are pickled. workers: 1 (the default) runs them
    here; None a process per core. The caller may use each result while the later ones
    are still being computed. An exception in a piece is raised here; a worker that dies
    or cannot be forked leaves its pieces to this process.
    """
    global _WORK
    jobs = list(jobs)
    workers = min(cores() if workers is None else workers, len(jobs))
    if workers < 2:
        yield from (work(job) for job in jobs)
        return
    # Here, not at the top: the process pool's imports cost 30 ms, and every command and
    # node imports this module for cores() (kinematics_many's threads).
    from concurrent.futures import ProcessPoolExecutor
    from concurrent.futures.process import BrokenProcessPool
    import multiprocessing
    done = 0
    _WORK = work
    pool = None
    try:
        pool = ProcessPoolExecutor(workers, mp_context=multiprocessing.get_context('fork'))
        for future in [pool.submit(_run, job) for job in jobs]:
            result = future.result()
            done += 1
            yield result
    except (BrokenProcessPool, OSError):
        # A worker died (the kernel's out-of-memory killer, a signal) or none could be
        # forked: the pieces not done yet run here, which gives the same numbers.
        pass
    finally:
        # After an error (or a caller that stopped early) the pieces not started are
        # dropped, not run to the end before the error is seen.
        if pool is not None:
            pool.shutdown(cancel_futures=True)
        _WORK = None
    yield from (work(job) for job in jobs[done:])
