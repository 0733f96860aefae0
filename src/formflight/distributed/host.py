"""An agent host process: ``python -m formflight.distributed.host --connect ... --run ...``.

It connects to the coordinator's zenoh session, takes the scenario's text from
it, builds the scenario's planner for its drones (``agent.AgentGroup``), holds
one liveliness token per drone, and answers phase messages until told to
stop. It leaves by itself, so nothing is orphaned, when the coordinator's
token goes away or its session, this host's router, is gone (the coordinator
ended, or hung past its lease), or when no message has come for ``IDLE_S``.

With ``--realtime`` it ticks on its own timer instead (``realtime.HostClock``).

``FORMFLIGHT_DROP_PHASES=K`` (for tests of the protocol) makes it ignore every
K-th phase message, as a lossy network would.
"""

from __future__ import annotations

import argparse
import os
import queue
import sys
import time
from typing import Any

# The longest a host waits for a message before it leaves [s].
IDLE_S = 60.0
# How long a host asks the coordinator for the scenario before it gives up [s].
SCENARIO_S = 30.0
# How often a waiting host looks whether its router (the coordinator) is still there [s].
CHECK_S = 0.25


def main(argv: list[str] | None = None) -> int:
    """Run one agent host until stopped; its exit status."""
    parser = argparse.ArgumentParser(prog="formflight.distributed.host")
    parser.add_argument("--connect", required=True, help="the coordinator's endpoint")
    parser.add_argument("--run", required=True, help="the run id (keys formflight/RUN/...)")
    parser.add_argument("--host", type=int, required=True, help="this host's number")
    parser.add_argument("--drones", required=True, help="comma-separated drone indices")
    parser.add_argument("--realtime", action="store_true",
                        help="tick on this host's own timer (distributed.realtime)")  # fmt: skip
    args = parser.parse_args(argv)

    import zenoh

    from formflight.distributed.agent import AgentGroup
    from formflight.distributed.coordinator import host_planner
    from formflight.distributed.wire import EVENTS, PHASE, STOP, decode, encode
    from formflight.distributed.zenoh_transport import check_chunk, config
    from formflight.io.scenario import parse_scenario
    from formflight.simulation.messages import link_settings

    prefix = f"formflight/{check_chunk('run id', args.run)}"
    drop_every = int(os.environ.get("FORMFLIGHT_DROP_PHASES", "0"))
    inbox: queue.Queue[Any] = queue.Queue()
    session = zenoh.open(config("client", connect=[args.connect]))
    try:
        # Asked again until answered: a query sent before the router has told this new
        # client of the coordinator's queryable ends at once with no reply.
        text = None
        asked_until = time.monotonic() + SCENARIO_S
        while text is None and time.monotonic() < asked_until:
            for reply in session.get(f"{prefix}/scenario", timeout=SCENARIO_S):
                if reply.ok is not None:
                    text = bytes(reply.ok.payload.to_bytes()).decode()
            if text is None:
                time.sleep(0.05)
        if text is None:
            sys.stderr.write("formflight host: error: the coordinator gave no scenario\n")
            return 2
        scenario = parse_scenario(text, "coordinator")
        drones = [int(d) for d in args.drones.split(",") if d]
        group = AgentGroup(host_planner(scenario), drones, link_settings(scenario))
        group.host = args.host

        left: list[bool] = []

        def gone(sample: Any) -> None:
            if sample.kind == zenoh.SampleKind.DELETE:
                left.append(True)
                inbox.put(None)  # the coordinator has gone: leave

        watch = session.liveliness().declare_subscriber(f"{prefix}/coordinator", gone)
        subs = [session.declare_subscriber(f"{prefix}/phase/{to}",
                                           lambda s: inbox.put(bytes(s.payload.to_bytes())))
                for to in (args.host, "all")]  # fmt: skip
        pub = session.declare_publisher(f"{prefix}/done/{args.host}")
        tokens = [session.liveliness().declare_token(f"{prefix}/alive/{scenario.drones[d].id}")
                  for d in drones]  # fmt: skip
        if args.realtime:
            from formflight.distributed.realtime import HostClock

            def get(timeout: float) -> bytes | None:
                try:
                    data: bytes | None = inbox.get(timeout=timeout)
                except queue.Empty:
                    return None
                return data

            def stopped() -> bool:
                return bool(left) or not list(session.info.routers_zid())

            clock = HostClock(group, scenario.simulation.dt_planner, pub.put)
            return clock.serve(get, stopped, IDLE_S)
        seen = 0
        quiet_since = time.monotonic()
        while True:
            try:
                data = inbox.get(timeout=CHECK_S)
            except queue.Empty:
                # The coordinator's session is this host's router: without it, or after a
                # minute of silence, the run is over.
                if not list(session.info.routers_zid()):
                    return 0
                if time.monotonic() - quiet_since > IDLE_S:
                    return 0
                continue
            quiet_since = time.monotonic()
            if data is None:
                return 0
            msg = decode(data)
            if msg.kind == STOP:
                return 0
            if msg.kind not in (PHASE, EVENTS):
                continue
            seen += 1
            if drop_every and seen % drop_every == 0 and msg.kind == PHASE:
                continue  # as if lost on the way
            answer = group.handle(msg)
            if answer is not None:
                pub.put(encode(answer))
        del watch, subs, tokens
    finally:
        session.close()


if __name__ == "__main__":
    sys.exit(main())
