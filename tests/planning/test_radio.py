"""The message layer's link models, driven tick by tick without the simulator.

Each model is checked against what its definition gives independently of the code:
exact delivery ticks where a model is deterministic, brute force over the same draws
where it is not, and otherwise the closed form of its distribution with a band of four
standard deviations (a false alarm about once in 16,000 runs; every draw is seeded, so
a test either always passes or always fails).
"""

from __future__ import annotations

import math
from fractions import Fraction

import numpy as np
import pytest
from scipy import stats as scipy_stats

from formflight.dynamics import layout as L
from formflight.errors import InvalidArgumentError
from formflight.planning.radio import (
    OUT,
    LinkParams,
    LinkSettings,
    Radio,
    Resolver,
)

DT = 0.05  # planner period [s]
NEVER = math.inf


def uniform(**given: float) -> Resolver:
    """Every link alike: a perfect link's parameters with ``given`` laid over them."""

    def resolve(sender: np.ndarray, receiver: np.ndarray) -> LinkParams:
        base = LinkParams.perfect(sender.size)
        return LinkParams(
            **{
                name: np.full(sender.size, float(given[name])) if name in given
                else getattr(base, name)
                for name in LinkParams.__dataclass_fields__
            }
        )  # fmt: skip

    return resolve


def link_settings(
    n: int,
    resolve: Resolver | None = None,
    period: float | list[float] = DT,
    phase: float | list[float] = 0.0,
    max_delay: float = 0.0,
    send_fails: float | list[float] = NEVER,
    receive_fails: float | list[float] = NEVER,
    seed: int = 0,
) -> LinkSettings:
    def per_drone(value: float | list[float]) -> np.ndarray:
        return np.array(np.broadcast_to(np.asarray(value, dtype=float), (n,)))

    return LinkSettings(
        send_period=per_drone(period),
        send_phase=per_drone(phase),
        resolve=resolve or uniform(),
        max_delay=max_delay,
        send_fails=per_drone(send_fails),
        receive_fails=per_drone(receive_fails),
        seed=seed,
    )


def all_pairs(n: int) -> tuple[np.ndarray, np.ndarray]:
    """(receiver, sender) of every ordered pair of distinct drones."""
    receiver, sender = np.nonzero(~np.eye(n, dtype=bool))
    return receiver, sender


def tagged_state(n: int, tick: int, positions: np.ndarray | None = None) -> np.ndarray:
    """States whose velocities name the tick and the drone, to tell packets apart."""
    x = np.zeros((n, L.N_STATE))
    x[:, L.VX] = tick
    x[:, L.VY] = np.arange(n)
    if positions is not None:
        x[:, L.POS] = positions
    return x


def fly(
    radio: Radio,
    ticks: int,
    receiver: np.ndarray,
    sender: np.ndarray,
    positions: np.ndarray | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """Tick ``radio`` with a planner listening on the given links; per tick and link,
    the held packet's send time and its tick tag (-1 where nothing was heard)."""
    token = object()
    rows = np.arange(receiver.size)
    sent_at = np.empty((ticks, receiver.size))
    tag = np.empty((ticks, receiver.size), dtype=np.int64)
    for i in range(ticks):
        radio.begin_tick(i * DT, tagged_state(radio.n, i, positions), np.zeros((radio.n, 4)))
        radio.listen(receiver, sender, token)
        heard = radio.receive(rows)
        sent_at[i] = heard.sent_at
        tag[i] = np.where(heard.heard, heard.state[:, L.VX], -1).astype(np.int64)
    return sent_at, tag


def fresh_each_tick(sent_at: np.ndarray) -> np.ndarray:
    """(ticks, links) bool: the packet sent this tick was received this tick."""
    now = (np.arange(sent_at.shape[0]) * DT)[:, None]
    return np.abs(sent_at - now) < 1e-9


# -- perfect links -------------------------------------------------------------------


def _perfect(n: int, period: list[float], ideal: bool) -> LinkSettings:
    """Perfect links two ways: the ideal flag (no draws made), or a link model of zeros."""
    if not ideal:
        return link_settings(n, period=period)
    never = np.full(n, NEVER)
    return LinkSettings(
        np.array(period), np.zeros(n), send_fails=never, receive_fails=never, perfect=True
    )


@pytest.mark.parametrize("ideal", [True, False], ids=["ideal", "zero link model"])
def test_a_perfect_link_delivers_this_ticks_packet_and_then_its_plan(ideal: bool) -> None:
    n = 3
    # Drone 0 sends every other tick, so the second tick shows the held packet kept.
    settings = _perfect(n, [2 * DT, DT, DT], ideal)
    radio = Radio(n, settings, DT)
    receiver, sender = np.array([1, 2]), np.array([0, 1])  # a chain 0 -> 1 -> 2
    token = object()
    state = tagged_state(n, 0, np.arange(3 * n, dtype=float).reshape(n, 3))
    flying = np.arange(4 * n, dtype=float).reshape(n, 4) + 100.0
    radio.begin_tick(0.0, state, flying)
    radio.listen(receiver, sender, token)
    heard = radio.receive(np.array([0, 1]))
    np.testing.assert_array_equal(heard.heard, [True, True])
    np.testing.assert_array_equal(heard.sent_at, [0.0, 0.0])
    np.testing.assert_array_equal(heard.age, [0.0, 0.0])
    np.testing.assert_array_equal(heard.state, state[[0, 1]])
    np.testing.assert_array_equal(heard.flown, flying[[0, 1]])
    assert np.isnan(heard.plan).all()  # nothing planned yet this tick
    # The planner resolves the chain in order: what 0 publishes, 1 reads in the same tick.
    plan0 = np.array([[1.0, 2.0, 3.0, 0.5]])
    radio.publish(np.array([0]), plan=plan0, target=plan0[:, :3], anchor=-plan0[:, :3],
                  transit=True, status=OUT, level=0, report=7.5)  # fmt: skip
    up = radio.receive(np.array([0]))
    np.testing.assert_array_equal(up.plan, plan0)
    np.testing.assert_array_equal(up.target, plan0[:, :3])
    np.testing.assert_array_equal(up.anchor, -plan0[:, :3])
    assert up.transit[0] and up.status[0] == OUT and up.level[0] == 0 and up.report[0] == 7.5
    plan1 = np.array([[4.0, 5.0, 6.0, -0.5]])
    radio.publish(np.array([1]), plan=plan1, level=1)
    np.testing.assert_array_equal(radio.receive(np.array([1])).plan, plan1)
    # Next tick 0 sends nothing: link 0 -> 1 still holds tick 0's whole packet, one tick old.
    radio.begin_tick(DT, tagged_state(n, 1), flying)
    radio.listen(receiver, sender, token)
    held = radio.receive(np.array([0, 1]))
    np.testing.assert_array_equal(held.sent_at, [0.0, DT])
    np.testing.assert_array_equal(held.age, [DT, 0.0])
    np.testing.assert_array_equal(held.plan[0], plan0[0])
    np.testing.assert_array_equal(held.state[0], state[0])
    assert held.level[0] == 0 and held.report[0] == 7.5
    assert np.isnan(held.plan[1]).all()  # drone 1's new packet, not yet planned


def test_a_link_never_heard_is_empty() -> None:
    n = 3
    # Drone 0 never sends (its radio fails at 0); drone 1's first packet is due at 1 s.
    radio = Radio(n, link_settings(n, phase=[0.0, 1.0, 0.0], send_fails=[0.0, NEVER, NEVER]))
    radio.begin_tick(0.0, tagged_state(n, 0), np.zeros((n, 4)))
    radio.listen(np.array([2, 2]), np.array([0, 1]), object())
    heard = radio.receive(np.array([0, 1]))
    np.testing.assert_array_equal(heard.sender, [0, 1])
    np.testing.assert_array_equal(heard.heard, [False, False])
    np.testing.assert_array_equal(heard.sent_at, [-np.inf, -np.inf])
    np.testing.assert_array_equal(heard.age, [np.inf, np.inf])
    for name in ("state", "flown", "plan", "target", "anchor", "report"):
        assert np.isnan(getattr(heard, name)).all(), name
    np.testing.assert_array_equal(heard.transit, [False, False])
    np.testing.assert_array_equal(heard.status, [OUT, OUT])
    np.testing.assert_array_equal(heard.level, [-1, -1])
    assert radio.stats.sent == 0


# -- independent (Bernoulli) loss ----------------------------------------------------


def test_bernoulli_loss_delivers_a_binomial_fraction_and_counts_every_packet() -> None:
    n, ticks, p = 30, 60, 0.3
    radio = Radio(n, link_settings(n, uniform(loss=p), seed=1))
    receiver, sender = all_pairs(n)
    sent_at, _ = fly(radio, ticks, receiver, sender)
    # Zero delay: a packet is received in the tick it is sent, or never.
    got = int(fresh_each_tick(sent_at).sum())
    packets = receiver.size * ticks
    assert radio.stats.sent == packets
    assert radio.stats.delivered == got
    assert radio.stats.lost == packets - got
    assert radio.stats.late == 0
    # Each packet independently delivered with 1 - p: binomial mean and variance.
    assert abs(got - packets * (1 - p)) <= 4 * math.sqrt(packets * p * (1 - p))


def test_packets_in_flight_are_the_difference_between_sent_and_delivered_plus_lost() -> None:
    n, ticks, p, delay = 8, 80, 0.2, 0.12  # delivered 3 ticks after sending (0.15 >= 0.12)
    stop = 60 * DT  # radios stop sending, and what is in flight lands
    radio = Radio(n, link_settings(n, uniform(loss=p, delay=delay), max_delay=delay,
                                   send_fails=stop, seed=2))  # fmt: skip
    receiver, sender = all_pairs(n)
    token, rows = object(), np.arange(receiver.size)
    counts, held = [], []
    for i in range(ticks):
        radio.begin_tick(i * DT, tagged_state(n, i), np.zeros((n, 4)))
        radio.listen(receiver, sender, token)
        held.append(radio.receive(rows).sent_at)
        s = radio.stats
        counts.append((s.sent, s.delivered, s.lost))
    # A fixed delay keeps the order, so every delivered packet is held for a tick: the
    # packets sent at tick k that arrive are the links holding tick k's at tick k + 3.
    held_arr = np.array(held)
    arrived = np.array([np.sum(np.abs(held_arr[k + 3] - k * DT) < 1e-9) for k in range(ticks - 3)])
    assert arrived.sum() == radio.stats.delivered
    for i, (sent, delivered, lost) in enumerate(counts):
        in_flight = arrived[max(i - 2, 0) : i + 1].sum()  # sent at ticks i-2..i, unlost
        assert sent == delivered + lost + in_flight, i
    assert radio.stats.sent == receiver.size * 60  # ticks 0..59 send, none after
    assert radio.stats.sent == radio.stats.delivered + radio.stats.lost


# -- bursts (Gilbert-Elliott) --------------------------------------------------------


def test_gilbert_elliott_loss_rate_is_the_stationary_mix() -> None:
    n, ticks = 20, 400
    p_bad, p_good, loss_good, loss_bad = 0.1, 0.3, 0.05, 0.8
    burst = uniform(p_bad=p_bad, p_good=p_good, loss_good=loss_good, loss_bad=loss_bad)
    radio = Radio(n, link_settings(n, burst, seed=3))
    receiver, sender = all_pairs(n)
    lost = ~fresh_each_tick(fly(radio, ticks, receiver, sender)[0])
    # Stationary distribution of the two-state chain, and the loss it gives.
    pi_bad = p_bad / (p_bad + p_good)
    q = pi_bad * loss_bad + (1 - pi_bad) * loss_good
    # The chain makes losses correlated: lag-k covariance (loss_bad - loss_good)^2 pi_B
    # pi_G lam^k with lam = 1 - p_bad - p_good, so the variance of a link's count over T
    # packets is at most T [q (1-q) + 2 (loss_bad - loss_good)^2 pi_B pi_G lam / (1 - lam)].
    lam = 1 - p_bad - p_good
    per_packet = q * (1 - q) + 2 * (loss_bad - loss_good) ** 2 * pi_bad * (1 - pi_bad) * lam / (
        1 - lam
    )
    packets = lost.size
    assert abs(lost.sum() - packets * q) <= 4 * math.sqrt(packets * per_packet)


def test_a_new_links_chain_starts_in_its_stationary_distribution() -> None:
    # One tick of 39,800 new links: their first packets are lost as often as in the long run.
    n, p_bad, p_good, loss_bad = 200, 0.1, 0.3, 1.0
    radio = Radio(n, link_settings(n, uniform(p_bad=p_bad, p_good=p_good, loss_bad=loss_bad)))
    receiver, sender = all_pairs(n)
    lost = ~fresh_each_tick(fly(radio, 1, receiver, sender)[0])
    q = p_bad / (p_bad + p_good) * loss_bad  # a chain started good would lose none
    m = lost.size
    assert abs(lost.sum() - m * q) <= 4 * math.sqrt(m * q * (1 - q))


def test_gilbert_elliott_bursts_and_their_correlation_are_the_chains() -> None:
    # loss_good = 0, loss_bad = 1: the losses are the chain's bad states.
    n, ticks, p_bad, p_good = 16, 1000, 0.05, 0.25
    burst = uniform(p_bad=p_bad, p_good=p_good, loss_good=0.0, loss_bad=1.0)
    radio = Radio(n, link_settings(n, burst, seed=4))
    receiver, sender = all_pairs(n)
    lost = ~fresh_each_tick(fly(radio, ticks, receiver, sender)[0])  # (ticks, links)
    # A burst ends after each of its packets with probability p_good: geometric lengths of
    # mean 1/p_good. Their mean is the packets lost over the bursts that ended, counting
    # the packets that could end one (all but each link's last): bursts cut by the ends of
    # the record then count as far as they are seen, so the estimate has no censoring bias.
    at_risk = int(lost[:-1].sum())
    ended = int((lost[:-1] & ~lost[1:]).sum())
    # Delta method: p_good_hat has variance p_good (1 - p_good)/at_risk.
    sd_mean = math.sqrt((1 - p_good) / (p_good**3 * at_risk))
    assert abs(at_risk / ended - 1 / p_good) <= 4 * sd_mean
    # Lag-1 autocorrelation of a two-state chain: 1 - p_bad - p_good. The sample value is
    # (to the ends of the record) 1 - p_bad_hat - p_good_hat of the transition counts, whose
    # variances are p (1 - p) over the packets in the state left: pi_B T and pi_G T.
    x = lost.astype(float)
    c = x - x.mean()
    r1 = float((c[1:] * c[:-1]).sum() / (c * c).sum())
    total = lost.size
    pi_bad = p_bad / (p_bad + p_good)
    var = p_good * (1 - p_good) / (total * pi_bad) + p_bad * (1 - p_bad) / (total * (1 - pi_bad))
    assert abs(r1 - (1 - p_bad - p_good)) <= 4 * math.sqrt(var)


# -- delay and jitter ----------------------------------------------------------------


@pytest.mark.parametrize(("delay", "lag"), [(0.12, 3), (0.1, 2), (0.0, 0), (0.01, 1)])
def test_a_fixed_delay_delivers_at_the_first_tick_at_or_after_arrival(
    delay: float, lag: int
) -> None:
    n, ticks = 2, 30
    radio = Radio(n, link_settings(n, uniform(delay=delay), max_delay=delay))
    sent_at, tag = fly(radio, ticks, *all_pairs(n))
    for i in range(ticks):
        # At tick i the newest packet that has arrived was sent at tick i - lag.
        want = i - lag if i >= lag else -1
        np.testing.assert_array_equal(tag[i], [want, want])
        if want >= 0:
            np.testing.assert_allclose(sent_at[i], want * DT, rtol=0, atol=1e-12)


def test_jitter_spreads_arrivals_uniformly_over_delay_to_delay_plus_jitter() -> None:
    # One packet a second, at most 0.43 s in flight: each lands before the next is sent.
    n, ticks, delay, jitter, period = 20, 800, 0.03, 0.4, 1.0
    radio = Radio(n, link_settings(n, uniform(delay=delay, jitter=jitter), period=period,
                                   max_delay=delay + jitter, seed=5))  # fmt: skip
    _, tag = fly(radio, ticks, *all_pairs(n))
    # The lag in ticks of each packet's first appearance.
    new = np.diff(tag, axis=0, prepend=-1) != 0
    new &= tag >= 0
    lags = (np.nonzero(new)[0] - tag[new]).astype(int)
    assert lags.min() >= 1
    # Arrival delay + jitter u, u uniform on [0, 1]: delivered at lag l when it falls in
    # ((l-1) DT, l DT], so P(l) is the length of that interval's u-range.
    edges = np.arange(0, 11) * DT
    u_edges = np.clip((edges - delay) / jitter, 0.0, 1.0)
    p = np.diff(u_edges)
    p = p[p > 0]
    observed = np.bincount(lags, minlength=p.size + 1)[1:]
    assert observed.size == p.size  # no lag beyond delay + jitter
    # Pearson's chi-square; a p-value of 1e-5 is the tail of a 4.4-sigma normal band.
    _, p_value = scipy_stats.chisquare(observed, p * observed.sum())
    assert p_value > 1e-5


class _Recorded:
    """A generator that hands out its draws and keeps a copy of each."""

    def __init__(self, rng: np.random.Generator) -> None:
        self.rng = rng
        self.draws: list[np.ndarray] = []

    def random(self, size: int | tuple[int, ...]) -> np.ndarray:
        out = self.rng.random(size)
        self.draws.append(out.copy())
        return out


def test_out_of_order_arrivals_keep_the_newest_and_count_the_late_ones() -> None:
    # Jitter six times the send period: packets overtake each other all the time.
    n, ticks, delay, jitter = 2, 2000, 0.01, 0.3
    radio = Radio(n, link_settings(n, uniform(delay=delay, jitter=jitter),
                                   max_delay=delay + jitter, seed=6))  # fmt: skip
    recorder = _Recorded(radio._rng)
    radio._rng = recorder  # type: ignore[assignment]
    receiver, sender = np.array([1]), np.array([0])
    sent_at, tag = fly(radio, ticks, receiver, sender)
    # Each packet draws five uniforms, its jitter the last (module docstring's order).
    per_packet = [d for d in recorder.draws if d.ndim == 2]
    assert len(per_packet) == ticks
    arrival = np.arange(ticks) * DT + delay + jitter * np.array([d[4, 0] for d in per_packet])
    # Brute force: at each tick the newest packet by send time among those arrived; a packet
    # arriving when a newer one is (or becomes, in the same tick) held is late.
    held, late, delivered = -1, 0, 0
    for i in range(ticks):
        t = i * DT
        landing = np.flatnonzero((arrival <= t) & ((arrival > t - DT) if i else True))
        delivered += len(landing)
        if landing.size:
            newest = int(landing.max())
            late += len(landing) - (newest > held)
            held = max(held, newest)
        assert tag[i, 0] == held, i
        if held >= 0:
            assert sent_at[i, 0] == pytest.approx(held * DT, abs=1e-12)
    assert late > 100  # the case is the one asked for
    assert radio.stats.late == late
    assert radio.stats.delivered == delivered
    assert radio.stats.sent == ticks


# -- range ---------------------------------------------------------------------------


def test_range_cuts_hard_beyond_range_and_falls_linearly_from_range_soft() -> None:
    rng_m, soft = 10.0, 6.0
    distances = [5.0, 7.0, 8.5, 9.5, 10.5, 20.0]
    per_distance, ticks = 20, 200
    # Receiver 0 at the origin, 20 senders on a circle at each distance.
    d = np.repeat(distances, per_distance)
    angle = np.linspace(0, 2 * np.pi, d.size, endpoint=False)
    pos = np.zeros((d.size + 1, 3))
    pos[1:, 0], pos[1:, 1], pos[:, 2] = d * np.cos(angle), d * np.sin(angle), 3.0
    n = pos.shape[0]
    radio = Radio(n, link_settings(n, uniform(range=rng_m, range_soft=soft), seed=7))
    sender = np.arange(1, n)
    got = fresh_each_tick(fly(radio, ticks, np.zeros(n - 1, dtype=int), sender, pos)[0])
    for j, dist in enumerate(distances):
        k = got[:, j * per_distance : (j + 1) * per_distance]
        p = float(np.clip((rng_m - dist) / (rng_m - soft), 0.0, 1.0))
        if p in (0.0, 1.0):
            assert k.mean() == p, dist  # no draw can change these
        else:
            m = k.size
            assert abs(k.sum() - m * p) <= 4 * math.sqrt(m * p * (1 - p)), dist


def test_a_hard_range_is_measured_when_the_packet_is_sent() -> None:
    # range_soft = range: every packet within range arrives, none beyond. The sender moves
    # away 0.1 m a tick from 9.05 m, so it is within 10 m for its first ten packets only.
    n, ticks = 2, 20
    radio = Radio(n, link_settings(n, uniform(range=10.0, range_soft=10.0)))
    token = object()
    fresh = []
    for i in range(ticks):
        pos = np.array([[0.0, 0.0, 0.0], [9.05 + 0.1 * i, 0.0, 0.0]])
        radio.begin_tick(i * DT, tagged_state(n, i, pos), np.zeros((n, 4)))
        radio.listen(np.array([0, 1]), np.array([1, 0]), token)
        fresh.append(radio.receive(np.array([0, 1])).age == 0.0)
    np.testing.assert_array_equal(np.array(fresh)[:, 0], [True] * 10 + [False] * 10)
    np.testing.assert_array_equal(np.array(fresh)[:, 1], [True] * 10 + [False] * 10)


# -- send period and phase -----------------------------------------------------------


def test_packets_go_out_at_the_first_tick_at_or_after_each_scheduled_time() -> None:
    periods = ["0.05", "0.1", "0.07", "0.13", "0.03", "0.25", "0.1"]
    phases = ["0", "0", "0.02", "0.3", "0", "0.049", "0.1"]
    n, ticks = len(periods) + 1, 120
    listener = n - 1
    radio = Radio(n, link_settings(n, period=[float(p) for p in periods] + [DT],
                                   phase=[float(p) for p in phases] + [0.0]))  # fmt: skip
    sender = np.arange(n - 1)
    sent_at, _ = fly(radio, ticks, np.full(n - 1, listener), sender)
    sends = fresh_each_tick(sent_at)
    # The schedule in exact arithmetic: a tick sends if a scheduled time phase + k period
    # lies in (previous tick, this tick], one packet however many fall there.
    dt = Fraction(1, 20)

    def due_by(i: int, period: Fraction, phase: Fraction) -> int:
        """How many scheduled times are at or before tick ``i``."""
        return 0 if i < 0 or i * dt < phase else math.floor((i * dt - phase) / period) + 1

    for j, (text_period, text_phase) in enumerate(zip(periods, phases, strict=True)):
        period, phase = Fraction(text_period), Fraction(text_phase)
        want = [due_by(i, period, phase) > due_by(i - 1, period, phase) for i in range(ticks)]
        np.testing.assert_array_equal(sends[:, j], want, err_msg=f"period {text_period}")


# -- radio failures ------------------------------------------------------------------


def test_a_failed_radio_sends_nothing_and_a_deaf_one_hears_nothing() -> None:
    # Drone 0 stops sending at 1 s; drone 2 stops receiving at 1.5 s. With a 0.12 s delay,
    # packets to 2 sent from 1.35 s on would land from 1.5 s: none may reach it.
    n, ticks, delay = 3, 60, 0.12
    send_stop, deaf_at, lag = 1.0, 1.5, 3
    radio = Radio(n, link_settings(n, uniform(delay=delay), max_delay=delay,
                                   send_fails=[send_stop, NEVER, NEVER],
                                   receive_fails=[NEVER, NEVER, deaf_at]))  # fmt: skip
    receiver, sender = all_pairs(n)
    _, tag = fly(radio, ticks, receiver, sender)
    # Brute force over every packet: sent at tick k while the sender's radio sends, landing
    # at tick k + 3, delivered if the receiver still hears then.
    sent = delivered = lost = 0
    expect = np.full((ticks, receiver.size), -1)
    for m, (r, s) in enumerate(zip(receiver, sender, strict=True)):
        for k in range(ticks):
            if s == 0 and k * DT >= send_stop - 1e-9:
                continue
            sent += 1
            land = k + lag
            if (land * DT) >= (deaf_at - 1e-9) and r == 2:
                lost += 1
            elif land < ticks:
                delivered += 1
                expect[land:, m] = k
    np.testing.assert_array_equal(tag, expect)
    assert (radio.stats.sent, radio.stats.delivered, radio.stats.lost) == (sent, delivered, lost)
    np.testing.assert_array_equal(radio.can_receive(1.45), [True, True, True])
    np.testing.assert_array_equal(radio.can_receive(deaf_at), [True, True, False])


# -- determinism ---------------------------------------------------------------------


def _fates(seed: int) -> tuple[np.ndarray, tuple[int, int, int, int]]:
    n = 6
    model = uniform(loss=0.2, delay=0.02, jitter=0.2, p_bad=0.1, p_good=0.4,
                    range=30.0, range_soft=10.0)  # fmt: skip
    radio = Radio(n, link_settings(n, model, max_delay=0.22, seed=seed))
    pos = np.column_stack([np.arange(n) * 5.0, np.zeros(n), np.full(n, 3.0)])
    _, tag = fly(radio, 200, *all_pairs(n), positions=pos)
    s = radio.stats
    return tag, (s.sent, s.delivered, s.lost, s.late)


def test_the_same_seed_gives_the_same_fates_and_another_seed_others() -> None:
    a, b, c = _fates(11), _fates(11), _fates(12)
    np.testing.assert_array_equal(a[0], b[0])
    assert a[1] == b[1]
    assert (a[0] != c[0]).mean() > 0.1  # most ticks' fates are drawn anew


# -- links listened to mid-run -------------------------------------------------------


@pytest.mark.parametrize("delay", [0.0, 0.12])
def test_a_link_first_listened_to_mid_tick_takes_this_ticks_packet(delay: float) -> None:
    n = 3
    radio = Radio(n, link_settings(n, uniform(delay=delay), max_delay=delay))
    first, both = object(), object()
    one = (np.array([1]), np.array([0]))
    two = (np.array([1, 2]), np.array([0, 0]))
    for i in range(5):
        radio.begin_tick(i * DT, tagged_state(n, i), np.zeros((n, 4)))
        radio.listen(*one, first)
    sent_before = radio.stats.sent
    # Tick 5: the planner adds link 0 -> 2 after the tick began (its sender already sent).
    radio.begin_tick(5 * DT, tagged_state(n, 5), np.zeros((n, 4)))
    radio.listen(*one, first)
    radio.listen(*two, both)
    assert radio.stats.sent == sent_before + 2  # tick 5's packet on both links
    heard = radio.receive(np.array([1]))
    if delay == 0.0:
        assert heard.heard[0] and heard.sent_at[0] == 5 * DT and heard.age[0] == 0.0
        plan = np.array([[1.0, 2.0, 3.0, 0.0]])
        radio.publish(np.array([0]), plan=plan)
        np.testing.assert_array_equal(radio.receive(np.array([1])).plan, plan)
    else:
        assert not heard.heard[0]  # nothing from before it existed; tick 5's is in flight
        for i in range(6, 9):
            radio.begin_tick(i * DT, tagged_state(n, i), np.zeros((n, 4)))
            radio.listen(*two, both)
        got = radio.receive(np.array([0, 1]))
        np.testing.assert_array_equal(got.state[:, L.VX], [5, 5])  # landed 3 ticks later


# -- a planner's own packet field ---------------------------------------------------


def test_a_carried_field_travels_with_its_packet_and_is_empty_before() -> None:
    # Drone 1 publishes the tick number times 10 in a carried field; with a 0.12 s delay
    # (3 ticks) drone 0 holds at tick k what was published at tick k - 3, the field's
    # empty value before anything arrived, and a drone may carry a field twice.
    n, ticks, lag = 2, 12, 3
    radio = Radio(n, link_settings(n, uniform(delay=0.12), max_delay=0.12))
    receiver, sender = np.array([0]), np.array([1])
    held = []
    for k in range(ticks):
        radio.begin_tick(k * DT, tagged_state(n, k), np.zeros((n, 4)))
        radio.listen(receiver, sender, receiver)
        radio.carry("note", 3, -np.inf)
        radio.carry("note", 3, -np.inf)
        heard = radio.receive(np.arange(1))
        held.append(heard.note[0].copy())
        radio.publish(np.arange(n), note=np.full((n, 3), 10.0 * k))
    expect = [np.full(3, 10.0 * (k - lag) if k >= lag else -np.inf) for k in range(ticks)]
    np.testing.assert_array_equal(held, expect)
    with pytest.raises(InvalidArgumentError, match="no packet field 'other'"):
        radio.publish(np.arange(n), other=1.0)
    with pytest.raises(InvalidArgumentError, match="no packet field 'state'"):
        radio.publish(np.arange(n), state=np.zeros((n, 12)))
