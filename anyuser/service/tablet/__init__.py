"""``anyuser tablet``: a touch-first web page for sketching jobs, bridged to Zenoh.

A Starlette app on uvicorn serves the static page from ``anyuser/service/tablet/static`` (no
build step) and a JSON API that forwards to the robots through one
:class:`anyuser.service.client.Client`:

* ``GET  /api/robots`` — live robots with their state
* ``GET  /api/robots/<id>/photo`` — a fresh ``anyuser.photo/1`` from the robot's camera
* ``POST /api/plan`` — ``{sketch, camera, robot}`` → the segments and the macro the policy picks
  for each (the plan overlay, computed here; nothing moves)
* ``POST /api/robots/<id>/register`` — ``{image, snapshot}`` → ``anyuser.registration/1``: the
  user's own photo registered to the robot's (or ``registration_failed`` with its figures)
* ``POST /api/robots/<id>/jobs`` — an ``anyuser.job/1`` → ack or error, as the robot answered
* ``GET  /api/robots/<id>/jobs/<job_id>/events`` — the job's events as Server-Sent Events
* ``GET  /api/robots/<id>/jobs/<job_id>`` — its journal record with the result
* ``POST /api/robots/<id>/control`` — ``{command, job_id?}`` (cancel, estop, resume)

Who may use it (:mod:`anyuser.service.tablet.guard`): requests whose ``Host`` is not this
server's (DNS rebinding) and browser requests from another origin are refused; an API ``POST``
must be ``application/json``; beyond loopback every API call must carry the session token
printed at start (the page loads with it in its URL once; it is a cookie from then on, never in
an API URL). Each page is its own user (a cookie id that owns the jobs it submits); the
operator's page (its own token) may cancel any job and resume. Bounded: a request that does not arrive
within :data:`REQUEST_TIMEOUT_S` is dropped, bodies over :data:`MAX_BODY` are refused before they
are read, at most :data:`MAX_CONNECTIONS` connections at once and :data:`PER_CLIENT` from one
client (past either, the oldest connection not in a request makes room, so STOP always gets
in), blocking calls on a bounded thread pool and control (cancel, e-stop, resume) on threads of
its own. Every refusal is a 4xx ``anyuser.error/1`` JSON body.

It binds 127.0.0.1 unless told otherwise; ``--host 0.0.0.0`` lets tablets on the network in
(with the token), and Zenoh should then be secured too (docs/protocol.md).
"""

from __future__ import annotations

from anyuser.service.tablet.api import MAX_BODY, REQUEST_TIMEOUT_S, STATIC
from anyuser.service.tablet.plan import plan_payload
from anyuser.service.tablet.server import MAX_CONNECTIONS, PER_CLIENT, TabletServer

__all__ = ["MAX_BODY", "MAX_CONNECTIONS", "PER_CLIENT", "REQUEST_TIMEOUT_S", "STATIC", "TabletServer",
           "plan_payload"]
