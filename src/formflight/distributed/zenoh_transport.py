"""Agent hosts as processes, and the coordinator's zenoh session that carries their messages.

No separate daemon: the coordinator's session is a zenoh router listening on a
free loopback port (or the endpoint given); the hosts are clients that
connect to it. Multicast scouting is off on both sides, so nothing is heard
from or sent to other machines unless an endpoint says so. Every key starts
with ``formflight/<run id>/``, so two runs never mix:

- ``phase/<host>``: the coordinator's phase messages to one host (``wire``), and
  ``phase/all`` a phase message every host gets alike (the guard's, the views), put once;
- ``done/<host>``: that host's answers;
- ``scenario``: a queryable that gives the hosts the scenario's TOML text;
- ``alive/<drone id>`` (liveliness, one token per drone, held by its host) and
  ``coordinator`` (the coordinator's token): a process that ends, however it
  ends, takes its tokens with it, and the others are told at once; one that
  hangs loses them when its lease (``LEASE_MS``) runs out.

A phase message not answered within ``RESEND_S`` is sent again (the host
answers a repeat with its kept answer); a host whose tokens are gone is lost,
and the run stops with ``AgentLost`` naming its drones.
"""

from __future__ import annotations

import json
import math
import os
import queue
import re
import signal
import subprocess
import sys
import time
import uuid
from collections.abc import Callable, Sequence
from typing import Any

import numpy as np

from formflight._forkserver import start_forkserver
from formflight.distributed.agent import bytes_events
from formflight.distributed.wire import (
    ANSWER,
    DONE,
    EVENTS,
    EVERY_HOST,
    PHASE,
    START,
    STATS,
    STOP,
    Message,
    decode,
    encode,
)
from formflight.errors import FormflightError
from formflight.result import Event

# Transport lease: a peer silent this long is gone [ms] (zenoh's default is 10 s).
LEASE_MS = 1000
# How long the coordinator waits for an answer before sending a phase again [s].
RESEND_S = 0.5
# How long the hosts have to start and say they are there [s].
START_S = 120.0
# The most times one phase is sent to a host that stays silent but alive.
MAX_SENDS = 40
# After SIGTERM, how long a host has to end before SIGKILL [s].
GRACE_S = 3.0
# The tick number of the request for the events, after the last tick.
EVENTS_TICK = 2**32 - 1
# And of the request for a real-time host's record.
STATS_TICK = 2**32 - 2
# A zenoh key chunk: no separators, wildcards or reserved characters.
_CHUNK = re.compile(r"^[^/*$?#\s]+$")


class AgentLost(FormflightError):
    """An agent host went away (killed, hung past its lease, or it failed)."""


def check_chunk(what: str, text: str) -> str:
    """``text`` if it can be one chunk of a zenoh key, else a one-line error naming it."""
    if not _CHUNK.match(text):
        raise FormflightError(
            f"{what} {text!r}: not usable in a zenoh key (no '/', '*', '$', '?', '#' or spaces)"
        )
    return text


def config(mode: str, listen: Sequence[str] = (), connect: Sequence[str] = ()) -> Any:
    """A zenoh configuration: ``mode`` (router or client), no multicast scouting, short lease."""
    import zenoh

    c = zenoh.Config()
    c.insert_json5("mode", json.dumps(mode))
    c.insert_json5("scouting/multicast/enabled", "false")
    c.insert_json5("transport/link/tx/lease", str(LEASE_MS))
    c.insert_json5("listen/endpoints", json.dumps(list(listen)))
    c.insert_json5("connect/endpoints", json.dumps(list(connect)))
    if mode == "router":
        c.insert_json5("adminspace/enabled", "true")  # its own locators, read below
    return c


def locators(session: Any) -> list[str]:
    """The endpoints a router session listens on (from its admin space)."""
    zid = str(session.info.zid())
    for reply in session.get(f"@/{zid}/router", timeout=5.0):
        if reply.ok is not None:
            return list(json.loads(bytes(reply.ok.payload.to_bytes()))["locators"])
    raise FormflightError("zenoh: the router did not say where it listens")


class ZenohTransport:
    """The coordinator's session and its agent host processes, for one run.

    Parameters
    ----------
    scenario_text : str
        The scenario's TOML, served to the hosts.
    drone_ids : sequence of str
        Every drone's id (keys of its liveliness token).
    hosts : sequence of sequence of int
        The drones of each host process.
    listen : str
        The endpoint the coordinator listens on; default any free loopback port.
    spawn : bool
        Start the hosts here; else they are started elsewhere (another machine, a
        vehicle) with the commands ``announce`` is given.
    announce : callable, optional
        With ``spawn=False``: called once the coordinator listens, before it waits for
        the hosts, with each host's command (``host_command``, ``python`` for the
        interpreter).
    env : dict, optional
        Extra environment of the host processes (tests).
    stop_on_loss : bool
        A lost host ends the run (``AgentLost``) instead of its drones flying their
        failsafe while the others go on.
    realtime : bool
        The hosts tick on their own timers (``distributed.realtime``).
    fork : bool
        Fork the hosts from a warm fork server (``HOST_PRELOAD`` imported once),
        each in its own session and named ``host_name(run_id)``; else start each
        as ``host_command``, a fresh interpreter.
    """

    def __init__(self, scenario_text: str, drone_ids: Sequence[str],
                 hosts: Sequence[Sequence[int]], listen: str = "tcp/127.0.0.1:0",
                 spawn: bool = True, env: dict[str, str] | None = None,
                 stop_on_loss: bool = False, realtime: bool = False,
                 fork: bool = True,
                 announce: Callable[[list[list[str]]], None] | None = None) -> None:  # fmt: skip
        import zenoh

        self.stop_on_loss = stop_on_loss
        self.realtime = realtime
        self.fork = fork
        self._lost: set[int] = set()
        for d in drone_ids:
            check_chunk("drone id", d)
        self.run_id = uuid.uuid4().hex[:12]
        self.hosts = [list(h) for h in hosts]
        self.ids = list(drone_ids)
        self._prefix = f"formflight/{self.run_id}"
        self._answers: queue.Queue[bytes] = queue.Queue()
        self._gone: queue.Queue[tuple[str, float]] = queue.Queue()
        self._procs: list[subprocess.Popen[bytes] | ForkedHost] = []
        self.lost_at: dict[str, float] = {}
        self.sends = 0
        self.resends = 0
        self.session = zenoh.open(config("router", listen=[listen]))
        try:
            self.endpoint = next(e for e in locators(self.session) if e.startswith("tcp/"))
            text = scenario_text.encode()
            self._queryable = self.session.declare_queryable(
                f"{self._prefix}/scenario", lambda q: q.reply(q.key_expr, text)
            )
            self._sub = self.session.declare_subscriber(
                f"{self._prefix}/done/*", lambda s: self._answers.put(bytes(s.payload.to_bytes()))
            )
            self._alive = self.session.liveliness().declare_subscriber(
                f"{self._prefix}/alive/*", self._liveliness, history=True
            )
            self._seen: set[str] = set()
            self._token = self.session.liveliness().declare_token(f"{self._prefix}/coordinator")
            self._pubs = [self.session.declare_publisher(f"{self._prefix}/phase/{h}")
                          for h in range(len(self.hosts))]  # fmt: skip
            self._to_all = self.session.declare_publisher(f"{self._prefix}/phase/all")
            if spawn:
                self._start(env)
            elif announce is not None:
                announce([["python", *self.host_command(h)[1:]] for h in range(len(self.hosts))])
            self._wait_for_hosts()
        except BaseException:
            self.close()
            raise

    # -- the hosts ------------------------------------------------------------------

    def host_command(self, host: int) -> list[str]:
        """The command that runs host ``host`` (the coordinator starts these)."""
        drones = ",".join(str(d) for d in self.hosts[host])
        return [sys.executable, "-m", "formflight.distributed.host", "--connect", self.endpoint,
                "--run", self.run_id, "--host", str(host), "--drones", drones,
                *(["--realtime"] if self.realtime else [])]  # fmt: skip

    def _start(self, env: dict[str, str] | None) -> None:
        # Forked from a warm fork server (the imports done once), else started afresh.
        if self.fork and start_forkserver(HOST_PRELOAD):
            import multiprocessing as mp

            ctx = mp.get_context("forkserver")
            for h in range(len(self.hosts)):
                argv = self.host_command(h)[3:]
                p = ctx.Process(target=_forked_host, args=(argv, dict(env or {}), self.run_id),
                                daemon=False)  # fmt: skip
                p.start()
                self._procs.append(ForkedHost(p))
            return
        full = {**os.environ, **(env or {})}
        for h in range(len(self.hosts)):
            # Its own process group: ended as a whole (close), never by the terminal's Ctrl-C.
            self._procs.append(subprocess.Popen(self.host_command(h), env=full,
                                                start_new_session=True))  # fmt: skip

    def _liveliness(self, sample: Any) -> None:
        import zenoh

        drone = str(sample.key_expr).rsplit("/", 1)[-1]
        if sample.kind == zenoh.SampleKind.PUT:
            self._seen.add(drone)
        else:
            self._gone.put((drone, time.monotonic()))

    def _wait_for_hosts(self) -> None:
        deadline = time.monotonic() + START_S
        while len(self._seen) < len(self.ids):
            for h, p in enumerate(self._procs):
                if p.poll() is not None:
                    raise AgentLost(f"agent host {h} ended at start (exit {p.returncode})")
            if time.monotonic() > deadline:
                missing = sorted(set(self.ids) - self._seen)
                raise AgentLost(f"agents {', '.join(missing)} did not start in {START_S:g} s")
            time.sleep(0.01)

    def pids(self) -> list[int]:
        """The host processes' ids, in host order."""
        return [p.pid for p in self._procs]

    # -- a phase --------------------------------------------------------------------

    def exchange(
        self, tick: int, phase: int, time_s: float, arrays: Sequence[tuple[np.ndarray, ...] | None]
    ) -> list[Message | None]:
        """Send each host its phase message and wait for every answer.

        A host given None, or lost while waiting (its liveliness tokens gone), answers
        None; with ``stop_on_loss`` a lost host raises ``AgentLost`` instead.
        """
        called = {h: a for h, a in enumerate(arrays) if a is not None and h not in self._lost}
        first = next(iter(called.values()), None)
        alike = len(called) > 1 and all(a is first for a in called.values())
        if first is not None and alike and len(called) == len(arrays) - len(self._lost):
            # The same message to every host not lost: one put, which the router copies.
            payload = encode(Message(PHASE, EVERY_HOST, tick, phase, time_s, first))
            payloads = dict.fromkeys(called, payload)
            self._to_all.put(payload)
            self.sends += 1
        else:
            payloads = {h: encode(Message(PHASE, h, tick, phase, time_s, a))
                        for h, a in called.items()}  # fmt: skip
            for h in called:
                self._pubs[h].put(payloads[h])
            self.sends += len(called)
        waiting = set(payloads)
        answers: dict[int, Message] = {}
        sent_at = dict.fromkeys(waiting, time.monotonic())
        count = dict.fromkeys(waiting, 1)
        while waiting:
            self._check_alive(tick, time_s)
            waiting -= self._lost
            if not waiting:
                break
            try:
                msg = decode(self._answers.get(timeout=0.05))
            except queue.Empty:
                now = time.monotonic()
                for h in waiting:
                    if now - sent_at[h] > RESEND_S:
                        if count[h] >= MAX_SENDS:
                            raise AgentLost(
                                f"agent host {h} answered nothing in {MAX_SENDS} sends of a phase"
                            ) from None
                        self._pubs[h].put(payloads[h])
                        sent_at[h], count[h] = now, count[h] + 1
                        self.resends += 1
                continue
            if msg.kind == DONE and (msg.tick, msg.phase) == (tick, phase) and msg.host in waiting:
                answers[msg.host] = msg
                waiting.discard(msg.host)
            # Anything else is a repeat of an answer already taken: dropped.
        return [answers.get(h) for h in range(len(arrays))]

    # -- real time (distributed.realtime) -----------------------------------------------

    def start_clock(self, epoch: float, ticks: int) -> None:
        """Tell every host the clock's epoch (wall time of tick 0) and the run's ticks."""
        start = np.array([[epoch, float(ticks)]])
        for h, pub in enumerate(self._pubs):
            pub.put(encode(Message(START, h, 0, 0, 0.0, (start,))))

    def send(self, msg: Message) -> None:
        """``msg`` to its host."""
        self._pubs[msg.host].put(encode(msg))
        self.sends += 1

    def receive(self, until: float) -> Message | None:
        """The next answer that comes before wall time ``until``, else None."""
        while True:
            wait = until - time.time()
            if wait <= 0:
                return None
            try:
                msg = decode(self._answers.get(timeout=wait))
            except queue.Empty:
                return None
            if msg.kind == ANSWER:
                return msg

    def host_stats(self, host: int) -> tuple[np.ndarray, np.ndarray] | None:
        """A real-time host's own record (late and missed states; state latencies [s])."""
        ask = encode(Message(STATS, host, STATS_TICK, 0, 0.0))
        self._pubs[host].put(ask)
        deadline = time.monotonic() + 5.0
        while time.monotonic() < deadline:
            try:
                msg = decode(self._answers.get(timeout=0.1))
            except queue.Empty:
                self._pubs[host].put(ask)
                continue
            if msg.kind == DONE and msg.tick == STATS_TICK and msg.host == host:
                return msg.arrays[0], msg.arrays[1]
        return None

    def lost(self) -> set[int]:
        """The hosts lost so far (``lost_at`` says when each drone's token went)."""
        self._check_alive(-1, math.nan)
        return set(self._lost)

    def events(self) -> list[Event]:
        """The record of the planner's decisions of the first host not lost (every host
        makes the same)."""
        first = next(h for h in range(len(self.hosts)) if h not in self._lost)
        ask = encode(Message(EVENTS, first, EVENTS_TICK, 0, 0.0))
        deadline = time.monotonic() + START_S
        self._pubs[first].put(ask)
        sent = time.monotonic()
        while time.monotonic() < deadline:
            try:
                msg = decode(self._answers.get(timeout=0.05))
            except queue.Empty:
                if time.monotonic() - sent > RESEND_S:
                    self._pubs[first].put(ask)
                    sent = time.monotonic()
                continue
            if msg.kind == DONE and msg.tick == EVENTS_TICK and msg.host == first:
                return bytes_events(msg.arrays[0])
        raise AgentLost(f"agent host {first} did not give its events")

    def _check_alive(self, tick: int, time_s: float) -> None:
        """Mark the hosts whose tokens went as lost (or raise, with ``stop_on_loss``)."""
        while True:
            try:
                drone, at = self._gone.get_nowait()
            except queue.Empty:
                return
            self.lost_at[drone] = at
            host = next(h for h, ds in enumerate(self.hosts) if self.ids.index(drone) in ds)
            if host in self._lost:
                continue
            self._lost.add(host)
            if self.stop_on_loss:
                names = ", ".join(self.ids[d] for d in self.hosts[host])
                raise AgentLost(f"agent host {host} (drones {names}) lost at t = {time_s:.2f} s "
                                f"(tick {tick}): its liveliness token went away")  # fmt: skip

    # -- the end --------------------------------------------------------------------

    def close(self) -> None:
        """Tell the hosts to stop, end their process groups (SIGTERM, then SIGKILL), close."""
        stop = encode(Message(STOP, 0, 0, 0, 0.0))
        for pub in getattr(self, "_pubs", []):
            try:
                pub.put(stop)
            except Exception:  # noqa: BLE001  # the session may already be closing
                pass
        end_processes(self._procs, GRACE_S)
        try:
            self.session.close()
        except Exception:  # noqa: BLE001
            pass

    def __enter__(self) -> ZenohTransport:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


# What the fork server imports once for the hosts forked from it.
HOST_PRELOAD = ["zenoh", "formflight.distributed.host", "formflight.distributed.coordinator",
                "formflight.distributed.realtime"]  # fmt: skip


def host_name(run_id: str) -> str:
    """A forked host's process name (``/proc/PID/comm``, 15 characters at most)."""
    return f"ffh{run_id}"[:15]


def _forked_host(argv: list[str], env: dict[str, str], run_id: str) -> None:
    """A host forked from the fork server: its own session (process group), named for
    its run, then ``host.main``."""
    import ctypes

    os.setsid()
    signal.signal(signal.SIGINT, signal.SIG_DFL)
    signal.signal(signal.SIGTERM, signal.SIG_DFL)
    os.environ.update(env)
    try:  # PR_SET_NAME: ps and top show the run's hosts by name
        ctypes.CDLL(None).prctl(15, host_name(run_id).encode(), 0, 0, 0)
    except (OSError, AttributeError):
        pass
    from formflight.distributed.host import main

    sys.exit(main(argv))


class ForkedHost:
    """A forked host process with the parts of ``subprocess.Popen`` that ending it uses."""

    def __init__(self, process: Any) -> None:
        self._p = process
        self.pid: int = process.pid

    @property
    def returncode(self) -> int | None:
        """Its exit status (minus the signal that ended it), None while it runs."""
        code: int | None = self._p.exitcode
        return code

    def poll(self) -> int | None:
        """Its exit status if it has ended."""
        return self.returncode

    def wait(self, timeout: float | None = None) -> int:
        """Wait for it to end; ``subprocess.TimeoutExpired`` if it does not in time."""
        self._p.join(timeout)
        if self._p.exitcode is None:
            raise subprocess.TimeoutExpired(f"agent host {self.pid}", timeout or 0.0)
        code: int = self._p.exitcode
        return code


def end_processes(procs: Sequence[subprocess.Popen[bytes] | ForkedHost], grace_s: float) -> None:
    """Wait up to ``grace_s`` for ``procs``, then SIGTERM their groups, then SIGKILL."""
    deadline = time.monotonic() + grace_s
    for p in procs:
        try:
            p.wait(max(0.0, deadline - time.monotonic()))
        except subprocess.TimeoutExpired:
            pass
    for sig, wait_s in ((signal.SIGTERM, grace_s), (signal.SIGKILL, None)):
        alive = [p for p in procs if p.poll() is None]
        for p in alive:
            try:
                os.killpg(p.pid, sig)
            except ProcessLookupError:
                pass
        for p in alive:
            try:
                p.wait(wait_s)
            except subprocess.TimeoutExpired:
                pass
    for p in procs:  # the groups too: anything a host started
        try:
            os.killpg(p.pid, signal.SIGKILL)
        except (ProcessLookupError, PermissionError):
            pass
