"""The two live processes: the follower and the master, each its side's testbed components in a
paced 1 kHz loop, exchanging UDP datagrams (section VI's teleoperator as a system).

Each runs the very components the offline loop runs (:class:`~huntcrossley.teleop.Master`,
:class:`~huntcrossley.teleop.Follower`, the environment and operator kernels), through the same
compiled steps, in the offline loop's order within a period:

master, period ``k`` (run time ``t = k dt``)
    send the forward packet ``k`` (its position and velocity); take every backward packet that
    has arrived (keeping the newest); set the silent-peer fade; render from the model and
    integrate the device under the user's force (:func:`~huntcrossley.teleop.master.master_step`).
follower, period ``k``
    take every forward packet that has arrived (keeping the newest); measure the contact force
    at its state; one control and estimation step; send the backward packet ``k`` with its
    estimate.

Session. The follower draws a session nonce (48 random bits) and answers pings from anyone
with its time and the nonce; the master pings it (:func:`estimate_offset`, twenty exchanges), then
sends *start* with the instant period 0 begins on the follower's clock, its duration, the silence
timeout and the nonce. The first start that carries the nonce (and passes
:func:`~huntcrossley.live.wire.start_problem`) binds the follower to its sender for the session
(``peer``, unless one was given): from then on everything from any other address is *foreign* and
dropped, pings included, so no second sender gets in. The follower acknowledges with the nonce.
*stop* from either side ends the session at the other. Every field of every packet is bounded
before use (:mod:`huntcrossley.live.wire`); a packet that fails is counted as malformed and
dropped.

Faults. The master expects the model it holds to be as old as that packet was when it arrived
(its measured one-way delay). Once no newer one has come for :data:`HOLD` s, it renders that model
only, fading the force linearly to zero over :data:`FADE` s (and back as fast when packets
resume); after ``peer_timeout`` s of silence it stops and reports the peer silent. The follower
keeps tracking the newest command it holds, so when commands stop it holds that position; after
``peer_timeout`` s it stops too. SIGINT (Ctrl-C) and SIGTERM stop either side cleanly: the loop
ends, the log is finished, the result is reported. So does a numeric error in a period
(``fault`` in the result, the session not completed). The master renders within its device's
limits (:mod:`huntcrossley.teleop.master`), whatever the follower sends; ``render_limit`` in its
result says what they clamped.

A hardware driver replaces the simulated device at one interface per side (docs/live.md):
the follower's ``sense(t, x, v) -> (force, surface)`` (the environment kernel here) and the
device state the follower component integrates, the master's user force ``operator(t)``.
"""

from __future__ import annotations

from huntcrossley.live.follower import run_follower
from huntcrossley.live.master import run_master
from huntcrossley.live.process import CONNECT_TIMEOUT, FADE, HOLD, PINGS, PeerError  # noqa: F401
from huntcrossley.live.process import Socket as _Socket  # noqa: F401  (kept importable here)
from huntcrossley.live.process import warm as _warm  # noqa: F401

__all__ = ["FADE", "HOLD", "PINGS", "run_follower", "run_master"]
