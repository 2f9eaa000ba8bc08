"""The live teleoperator: master and follower as real processes over UDP at 1 kHz (docs/live.md).

The testbed's components (:mod:`huntcrossley.teleop`) run in paced real-time loops, one process
per side, exchanging the packets of section VI as fixed-size checksummed datagrams:

- :mod:`~huntcrossley.live.wire`: the datagram format, its checks, addresses and sockets;
- :mod:`~huntcrossley.live.realtime`: clocks, the ping-pong clock offset, the paced loop and its
  timing metrics;
- :mod:`~huntcrossley.live.sides`: the follower and master processes (their faults);
- :mod:`~huntcrossley.live.link`: the user-space network emulator (the testbed's channel models);
- :mod:`~huntcrossley.live.log`: the per-period logs (flushed every second, finished atomically);
- :mod:`~huntcrossley.live.run`: ``live`` (three processes on 127.0.0.1), the metrics and the
  offline replay of the realised channel.
"""

from huntcrossley.live.run import metrics, run_live
from huntcrossley.live.sides import run_follower, run_master

__all__ = ["metrics", "run_follower", "run_live", "run_master"]
