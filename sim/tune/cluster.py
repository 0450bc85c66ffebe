"""Dask for ``minitaxis tune``: a local cluster without a dashboard, a remote scheduler
reached with bounded waits, and what securing it means.

Where trials run
----------------
``--workers N`` starts a :class:`distributed.LocalCluster` of ``N`` processes
on this machine (:func:`local_cluster`). Everything it opens listens on the
loopback interface only (``127.0.0.1``): the scheduler, the workers and
their nannies. Its dashboard is really off: Dask always starts an HTTP
server beside a scheduler, so this one is bound to a free loopback port and
answers ``/health`` only (no Bokeh dashboard, no ``/info``, no ``/json``, no
Prometheus ``/metrics``); the workers' HTTP servers likewise.

``--scheduler ADDRESS`` uses a running cluster (:func:`connect`), given as
``tcp://HOST:PORT`` or ``tls://HOST:PORT``. Every wait is bounded by
``--scheduler-timeout`` (default :data:`DEFAULT_TIMEOUT_S`): the connection and
Dask's handshake (a peer that accepts and never answers is refused after
that long; Dask's own handshake has no timeout), and the first worker ("no
workers after N s"). A signal (Ctrl-C, SIGTERM) ends every wait within a
tenth of a second.

Security, plainly
-----------------
A Dask scheduler reached over ``tcp://`` is **unauthenticated and
unencrypted**: anyone who can reach its port can submit code that its
workers run, with the workers' rights, and read what they compute. Expose
one only on a network you trust entirely, or use TLS: start the scheduler
and workers with certificates (``dask scheduler --protocol tls
--tls-ca-file ca.pem --tls-cert sched.pem --tls-key sched.key``, ``dask
worker tls://HOST:8786 --tls-ca-file ca.pem --tls-cert worker.pem --tls-key
worker.key``) and give this process its own certificate through Dask's
configuration, which :func:`connect` reads (``distributed.comm.tls`` in
``~/.config/dask/distributed.yaml``, or the environment variables
``DASK_DISTRIBUTED__COMM__TLS__CA_FILE``, ``..._CLIENT__CERT`` and
``..._CLIENT__KEY``; ``DASK_DISTRIBUTED__COMM__REQUIRE_ENCRYPTION=True``
refuses any plain ``tcp://``). Mutual TLS is the authentication Dask offers:
a peer without a certificate signed by your CA is refused.
"""

import asyncio
import re
import threading
import time

from minitaxis import limits
from minitaxis.errors import BadParameter

__all__ = ["SCHEMES", "DEFAULT_TIMEOUT_S", "ClusterError", "Stopped", "check_address",
           "local_cluster", "connect", "wait_for_workers", "LOOPBACK"]

SCHEMES = ("tcp", "tls")
DEFAULT_TIMEOUT_S = 30.0
"""How long a wait on a remote scheduler may take, s: the handshake, the first worker."""
LOOPBACK = "127.0.0.1"
_HTTP_ROUTES = ["distributed.http.health"]  # all a scheduler's or worker's HTTP port answers
_POLL_S = 0.1
_ADDRESS = re.compile(r"\A(?P<scheme>[a-z]+)://(?P<host>\[[0-9A-Fa-f:.]+\]|[A-Za-z0-9_.-]+)"
                      r":(?P<port>[0-9]{1,5})\Z")


class ClusterError(OSError):
    """The cluster cannot be reached or has no workers: a runtime failure (exit status 1)."""


class Stopped(Exception):
    """A signal asked the wait to end."""


def _shown(text):
    text = repr(text)
    return text if len(text) <= 80 else text[:80] + "...(%d characters)" % len(text)


def check_address(address):
    """``address`` if it is ``tcp://HOST:PORT`` or ``tls://HOST:PORT``; else BadParameter."""
    m = _ADDRESS.match(address) if isinstance(address, str) and len(address) < 300 else None
    host = m.group("host") if m else ""
    if m is None or m.group("scheme") not in SCHEMES or not 0 < int(m.group("port")) < 65536 \
            or len(host) > 253 or any(len(label) > 63 for label in host.split(".")):
        raise BadParameter("--scheduler %s is invalid: expected tcp://HOST:PORT or "
                           "tls://HOST:PORT (e.g. tcp://10.0.0.5:8786)" % _shown(address))
    return address


def local_cluster(workers):
    """``(cluster, client)``: a LocalCluster of ``workers`` processes, all on loopback, its
    dashboard off (the HTTP ports answer ``/health`` only; see the module docstring)."""
    import dask
    from distributed import Client, LocalCluster

    with dask.config.set({"distributed.scheduler.http.routes": _HTTP_ROUTES,
                          "distributed.worker.http.routes": _HTTP_ROUTES}):
        cluster = LocalCluster(n_workers=workers, threads_per_worker=1, processes=True,
                               host=LOOPBACK, dashboard_address=LOOPBACK + ":0",
                               scheduler_kwargs={"dashboard": False},
                               worker_dashboard_address=None)
        try:
            return cluster, Client(cluster)
        except BaseException:
            cluster.close()
            raise


def _deadline_wait(thread, timeout_s, stop, what):
    deadline = time.monotonic() + timeout_s
    while thread.is_alive():
        if stop is not None and stop():
            raise Stopped()
        left = deadline - time.monotonic()
        if left <= 0:
            raise ClusterError(what)
        thread.join(min(_POLL_S, left))


async def _identity(address, timeout_s, connection_args):
    from distributed.comm import connect as comm_connect

    async def probe():
        comm = await comm_connect(address, timeout=timeout_s, **connection_args)
        try:
            await comm.write({"op": "identity", "reply": True})
            return await comm.read()
        finally:
            await comm.close()

    return await asyncio.wait_for(probe(), timeout_s)


def connect(address, timeout_s=DEFAULT_TIMEOUT_S, stop=None):
    """A :class:`distributed.Client` of the scheduler at ``address`` (checked by
    :func:`check_address`), with Dask's security configuration (TLS: see the module
    docstring). Refused with :class:`ClusterError` (one line) when the scheduler does not
    complete the handshake within ``timeout_s``, or is not a Dask scheduler;
    :class:`Stopped` when ``stop()`` turns true meanwhile."""
    from distributed import Client
    from distributed.security import Security

    check_address(address)
    timeout_s = limits.timeout(timeout_s, "--scheduler-timeout")
    security = Security()
    box = {}

    def work():  # in a thread of its own, so that the wait stays bounded and interruptible
        try:
            ident = asyncio.run(_identity(address, timeout_s,
                                          security.get_connection_args("client")))
            if not isinstance(ident, dict) or ident.get("type") != "Scheduler":
                box["error"] = ClusterError("%s answered, but not as a Dask scheduler (%s)"
                                            % (address, _shown(ident)))
                return
            box["client"] = Client(address, timeout=timeout_s, security=security)
        except BaseException as e:  # handed to the waiting thread
            box["error"] = e

    thread = threading.Thread(target=work, name="minitaxis-dask-connect", daemon=True)
    thread.start()
    late = ("the Dask scheduler %s did not complete the handshake within %g s "
            "(--scheduler-timeout): is it a Dask scheduler, and reachable?" % (address, timeout_s))
    _deadline_wait(thread, timeout_s, stop, late)
    error = box.get("error")
    if error is not None:
        if isinstance(error, ClusterError):
            raise error
        if isinstance(error, (TimeoutError, asyncio.TimeoutError)):  # the probe's own deadline
            raise ClusterError(late)
        text = (str(error).strip().splitlines() or [type(error).__name__])[0][:200]
        raise ClusterError("cannot reach the Dask scheduler %s: %s: %s"
                           % (address, type(error).__name__, text))
    return box["client"]


def wait_for_workers(client, address, timeout_s=DEFAULT_TIMEOUT_S, stop=None):
    """The number of worker threads on ``client``'s cluster, waiting up to ``timeout_s`` for
    the first worker; :class:`ClusterError` ("no workers after N s") if none comes."""
    timeout_s = limits.timeout(timeout_s, "--scheduler-timeout")
    deadline = time.monotonic() + timeout_s
    while True:
        try:
            threads = sum(client.nthreads().values())
        except Exception as e:  # the scheduler went away meanwhile
            raise ClusterError("lost the Dask scheduler %s: %s" % (address, type(e).__name__))
        if threads:
            return threads
        if stop is not None and stop():
            raise Stopped()
        if time.monotonic() >= deadline:
            raise ClusterError("the Dask scheduler %s has no workers after %g s "
                               "(--scheduler-timeout): start `dask worker %s` on each machine "
                               "(with minitaxis installed)" % (address, timeout_s, address))
        time.sleep(_POLL_S)

