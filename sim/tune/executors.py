"""Where tuning trials run: here, one at a time or k at a time as one batch, or on Dask.

An executor has ``width`` (trials in flight at once), ``submit(task)`` ->
pending, ``wait(pending, timeout)`` -> the finished ones, ``result(p)``,
``cancel(pending)`` and ``close()``. The workers only simulate
(:func:`sim.tune.objective.evaluate`); they never see the storage.
"""

from minitaxis.errors import BadParameter
from sim.tune import cluster
from sim.tune.objective import evaluate, evaluate_many

__all__ = ["LocalExecutor", "BatchExecutor", "DaskExecutor"]


class _Pending:
    __slots__ = ("task", "outcome", "error")

    def __init__(self, task):
        self.task, self.outcome, self.error = task, None, None


class LocalExecutor:
    """Trials one at a time in this process; ``stop`` interrupts a trial between runs."""

    width = 1

    def __init__(self, stop=None):
        self.stop = stop

    def submit(self, task):
        return _Pending(task)

    def wait(self, pending, timeout):
        p = pending[0]
        try:
            p.outcome = evaluate(p.task, self.stop)
        except Exception as e:  # handed back to the loop, which records the trial as failed
            p.error = e
        return [p]

    def result(self, p):
        if p.error is not None:
            raise p.error
        return p.outcome

    def cancel(self, pending):
        pass

    def close(self):
        pass


class BatchExecutor(LocalExecutor):
    """``k`` trials at a time in this process, all their runs in one batch of the batch
    engine (:func:`sim.tune.objective.evaluate_many`); ``stop`` is checked before each
    batch."""

    def __init__(self, k, stop=None):
        if isinstance(k, bool) or not isinstance(k, int) or k < 1:
            raise BadParameter("k=%r is invalid: expected trials per batch >= 1" % (k,))
        super().__init__(stop)
        self.width = k

    def wait(self, pending, timeout):
        try:
            outcomes = evaluate_many([p.task for p in pending], self.stop)
        except Exception as e:  # handed back to the loop, which records the trials as failed
            for p in pending:
                p.error = e
        else:
            for p, outcome in zip(pending, outcomes):
                if isinstance(outcome, Exception):
                    p.error = outcome
                else:
                    p.outcome = outcome
        return list(pending)


class DaskExecutor:
    """Trials on a Dask cluster: a new ``LocalCluster`` of ``workers`` processes, or the
    existing one at ``scheduler`` (``tcp://HOST:PORT`` or ``tls://HOST:PORT``); as many
    trials in flight as it has worker threads. The workers only simulate
    (:func:`evaluate`); they never see the storage. Every wait on a remote scheduler is
    bounded by ``timeout`` seconds and ended by ``stop()`` (:mod:`sim.tune.cluster`)."""

    def __init__(self, workers=None, scheduler=None, timeout=cluster.DEFAULT_TIMEOUT_S,
                 stop=None):
        self._cluster = None
        self.scheduler = scheduler
        if scheduler is not None:
            self.client = cluster.connect(scheduler, timeout, stop)
            try:
                self.width = cluster.wait_for_workers(self.client, scheduler, timeout, stop)
            except BaseException:
                self.client.close()
                raise
        else:
            self._cluster, self.client = cluster.local_cluster(workers)
            self.width = workers or 1

    def submit(self, task):
        return self.client.submit(evaluate, task, pure=False)

    def wait(self, pending, timeout):
        import asyncio

        from distributed import wait

        try:
            done, _ = wait(pending, timeout=timeout, return_when="FIRST_COMPLETED")
        except (TimeoutError, asyncio.TimeoutError):
            return []
        return list(done)

    def result(self, fut):
        return fut.result()

    def cancel(self, pending):
        if pending:
            try:
                self.client.cancel(pending)
            except Exception:  # the scheduler is gone: nothing left to cancel
                pass

    def close(self):
        try:
            self.client.close(timeout=5)
        finally:
            if self._cluster is not None:
                self._cluster.close(timeout=10)
