"""How `clapview web serve` keeps one client from holding its connections: a request's head
(its line and headers) must arrive whole within a deadline, and too many requests at once
wait their turn instead of being turned away.

uvicorn times a connection out only once it has answered on it (keep-alive); a connection
that never sends a whole head (idle from the start, or sending it a byte at a time:
slowloris) it keeps for ever, and counts against `limit_concurrency`, past which every
request is answered 503. So the wall is set high and the deadline is added here, to
uvicorn's own h11 protocol; the work itself is bounded by a semaphore in the application.
"""

import asyncio

from clapview.errors import ClapviewError

HEAD_TIMEOUT_S = 10.0  # a request's line and headers arrive whole within this, or it is closed
KEEP_ALIVE_S = 5  # an idle connection after a response (uvicorn's timeout_keep_alive)
MAX_CONNECTIONS = 10_000  # uvicorn answers 503 past this many open connections
WORKERS = 32  # requests worked on at once; the others wait (no longer than QUEUE_WAIT_S)
QUEUE_WAIT_S = 30.0


def protocol(head_timeout_s=HEAD_TIMEOUT_S):
    """uvicorn's h11 protocol, closing a connection whose request head has not arrived
    whole `head_timeout_s` after the connection opened or its last response was sent
    (made here: uvicorn is imported only by a server)."""
    from uvicorn.protocols.http.h11_impl import H11Protocol

    class HeadDeadline(H11Protocol):
        def connection_made(self, transport):
            super().connection_made(transport)
            self._arm(None)

        def data_received(self, data):
            super().data_received(data)
            if self.cycle is not self._awaited_after:  # a new request's head is whole
                self._disarm()

        def on_response_complete(self):
            answered = self.cycle
            super().on_response_complete()
            if self.cycle is answered and not self.transport.is_closing():
                self._arm(answered)  # no pipelined request began: the next is awaited

        def connection_lost(self, exc):
            self._disarm()
            super().connection_lost(exc)

        def _arm(self, cycle):
            self._disarm()
            self._awaited_after = cycle
            self._head_deadline = self.loop.call_later(head_timeout_s, self._head_late)

        def _disarm(self):
            deadline = getattr(self, "_head_deadline", None)
            if deadline is not None:
                deadline.cancel()
            self._head_deadline = None

        def _head_late(self):
            self._head_deadline = None
            if not self.transport.is_closing():
                self.transport.close()

    return HeadDeadline


def config(app, head_timeout_s=HEAD_TIMEOUT_S):
    """uvicorn's settings for `web serve`: its deadlines, and a wall far past the work's
    own bound (WORKERS), so a crowd of idle connections does not turn participants away."""
    import uvicorn

    return uvicorn.Config(app, log_level="warning", http=protocol(head_timeout_s),
                          timeout_keep_alive=KEEP_ALIVE_S, limit_concurrency=MAX_CONNECTIONS)


class Queue:
    """At most `workers` requests worked on at once; the others wait their turn, for
    `wait_s` at most (then refused as a busy database is: ClapviewError, a 503)."""

    def __init__(self, workers=WORKERS, wait_s=QUEUE_WAIT_S):
        self.semaphore = asyncio.Semaphore(workers)
        self.wait_s = wait_s

    async def __aenter__(self):
        try:
            await asyncio.wait_for(self.semaphore.acquire(), self.wait_s)
        except TimeoutError:
            raise ClapviewError(f"{self.wait_s:g} s in the queue of requests") from None

    async def __aexit__(self, *exc):
        self.semaphore.release()
