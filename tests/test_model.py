"""System-model formulas against values computed by hand from the paper's equations."""

import dataclasses
import math

import numpy as np
import pytest

from edgesched.core.config import Config
from edgesched.core.contracts import OffloadProblem
from edgesched.model import channels, coverage, energy, queues
from edgesched.model.links import ShadowState, compute_links

CFG = Config()


def test_v2i_pathloss_by_hand():
    # 128.1 + 37.6 log10(0.1) = 90.5 dB at 100 m
    assert channels.v2i_pathloss_db(np.array([100.0]), CFG.channel)[0] == pytest.approx(90.5)
    # the 3-D distance uses the antenna heights: BS 25 m, vehicle 1.5 m
    d = channels.v2i_distance(np.array([[150.0 + 30.0, 150.0 + 40.0]]), CFG)[0]
    assert d == pytest.approx(math.sqrt(30**2 + 40**2 + 23.5**2))


def test_shadowing_ar1():
    ch = CFG.channel
    # no movement: fully correlated, the draw has no weight
    s = channels.shadowing_step(np.array([4.0]), np.array([0.0]), ch, np.array([1.0]))
    assert s[0] == pytest.approx(4.0)
    # Δd = D_c: ρ = e^-1, innovation sqrt(1 - e^-2) σ N
    s = channels.shadowing_step(np.array([4.0]), np.array([50.0]), ch, np.array([0.5]))
    assert s[0] == pytest.approx(math.exp(-1) * 4 + math.sqrt(1 - math.exp(-2)) * 8 * 0.5)
    # unseen vehicle (infinite move): a fresh N(0, σ) draw
    s = channels.shadowing_step(np.array([0.0]), np.array([np.inf]), ch, np.array([-1.25]))
    assert s[0] == pytest.approx(-10.0)


def test_los_probability_and_average_pathloss_by_hand():
    ch = CFG.channel
    # vehicle right below the UAV: elevation 90° → P_LoS = 1 / (1 + 9.61 exp(-0.16 (90 - 9.61)))
    p = channels.los_probability(np.array([58.5]), np.array([58.5]), ch)[0]
    assert p == pytest.approx(1 / (1 + 9.61 * math.exp(-0.16 * (90 - 9.61))))
    uav = np.array([[100.0, 100.0, 61.5]])
    veh = np.array([[100.0 + 60.0, 100.0]])
    d = math.sqrt(60**2 + 60**2)
    theta = math.degrees(math.asin(60 / d))   # 45°
    p_los = 1 / (1 + 9.61 * math.exp(-0.16 * (theta - 9.61)))
    fs = 20 * math.log10(4 * math.pi * d * 2.4e9 / 299_792_458.0)
    c_avg = fs + p_los * 1.0 + (1 - p_los) * 20.0
    assert channels.g2a_average_pathloss_db(veh, uav, CFG)[0, 0] == pytest.approx(c_avg)


def test_fading_statistics():
    rng = np.random.default_rng(0)
    ray = 10 ** (channels.rayleigh_fading_db(rng, (200000,)) / 10)
    assert ray.mean() == pytest.approx(1.0, rel=0.02)          # E|h|² = 1
    ric = 10 ** (channels.rician_fading_db(rng, (200000,), 10.0) / 10)
    assert ric.mean() == pytest.approx(1.0, rel=0.02)
    assert ric.std() < ray.std() / 2                            # K = 10 dB: much less spread


def test_link_rate_by_hand():
    # one vehicle, V2I holds RBs 0 and 1, G2A holds RB 2; 23 dBm spread over the link's RBs
    gain = np.zeros((1, 2, 4))
    gain[0, 0, :] = [60.0, 50.0, 0.0, 0.0]
    gain[0, 1, :] = [0.0, 0.0, 70.0, 0.0]
    cells = np.zeros((1, 2, 4), int)
    cells[0, 0, [0, 1]] = 1
    cells[0, 1, 2] = 1
    rates = channels.link_rates(cells, np.array([[23.0, 20.0]]), gain, 180e3, 1)
    snr0 = 10 ** ((23 - 10 * math.log10(2) + 60) / 10)
    snr1 = 10 ** ((23 - 10 * math.log10(2) + 50) / 10)
    assert rates[0, 0] == pytest.approx(180e3 * (math.log2(1 + snr0) + math.log2(1 + snr1)))
    assert rates[0, 1] == pytest.approx(180e3 * math.log2(1 + 10 ** (90 / 10)))


def test_noise_per_rb():
    assert channels.noise_per_rb_dbm(5.0, CFG.channel) == pytest.approx(-174 + 10 * math.log10(180e3) + 5)
    assert CFG.channel.n_rb == 55


def test_coverage_radius_and_association():
    r = coverage.coverage_radius(np.array([50.0, 100.0]), 42.44)
    assert r == pytest.approx([50 * math.tan(math.radians(42.44)), 100 * math.tan(math.radians(42.44))])
    assert r[0] / 50 == pytest.approx(0.914, abs=1e-3)
    uav = np.array([[0.0, 0.0, 50.0], [40.0, 0.0, 50.0]])
    veh = np.array([[20.0, 0.0], [-30.0, 0.0], [200.0, 0.0]])
    alpha = coverage.coverage_mask(veh, uav, CFG)
    assert alpha.tolist() == [[True, True, False], [True, False, False]]
    size = np.array([1.0, 2.0, 1.0])
    pl = channels.g2a_average_pathloss_db(veh, uav, CFG)
    assoc = coverage.associate(alpha, size, pl, CFG)
    # vehicle 0 sees both at equal path loss; UAV 1 has the lower load (1 vs 3 Mb) → UAV 1
    assert assoc.tolist() == [1, 0, -1]


def test_flight_energy_by_hand():
    fl = CFG.flight
    assert fl.p_hover_w == pytest.approx(168.49)
    assert fl.c_d == pytest.approx(0.5 * 0.6 * 1.225 * 0.05 * 0.503)
    prev = np.array([[0.0, 0.0, 60.0], [0.0, 0.0, 60.0], [0.0, 0.0, 60.0]])
    new = np.array([[0.0, 0.0, 60.0], [9.0, 12.0, 60.0], [0.0, 0.0, 55.0]])
    e = energy.flight_energy(prev, new, CFG, dt=1.0)
    assert e[0] == pytest.approx(168.49 + 10.0)                                   # hover + P_anc
    v = 15.0                        # rotary-wing (Zeng et al. 2019, eq. 12), by hand
    p0, pi, ut, v0 = 79.86, 88.63, 120.0, 4.03
    p_h = p0 * (1 + 3 * v**2 / ut**2) + pi * math.sqrt(math.sqrt(1 + v**4 / (4 * v0**4)) - v**2 / (2 * v0**2)) + fl.c_d * v**3
    assert e[1] == pytest.approx(p_h + 10.0)
    paper = energy.flight_energy(prev, new, dataclasses.replace(CFG, flight=dataclasses.replace(fl, model="paper")), dt=1.0)
    assert paper[1] == pytest.approx(168.49 / (1 + (v / 4.03) ** 2) + fl.c_d * v**3 + 10.0)   # eq. 77777 as written
    assert paper[1] < e[1] < e[0]                  # cruising beats hovering, but not by the paper's 3.4×
    assert e[2] == pytest.approx(168.49 + 0.3 * 20.0 * (-5.0) + 10.0)             # descent recovers
    up = energy.flight_energy(prev[:1], np.array([[0.0, 0.0, 70.0]]), CFG)[0]
    assert up == pytest.approx(168.49 + 20.0 * 10 + fl.c_d * 100 + 10.0)


def test_compute_and_comm_energy_by_hand():
    bits = np.array([1e6, 2e6])
    gamma = np.array([[1.0, 0.0, 0.0], [0.0, 0.5, 0.5]])
    e = energy.compute_energy(gamma, bits, CFG)
    # κ f³ T with T = γ D c / f
    assert e[0] == pytest.approx(1e-27 * (0.5e9) ** 3 * (1e6 * 1000 / 0.5e9))
    assert e[1] == pytest.approx(1e-27 * (5e9) ** 3 * (1e6 * 1000 / 5e9) + 1e-27 * (9e9) ** 3 * (1e6 * 1000 / 9e9))
    rates = np.array([[1e6, 0.0], [4e6, 2e6]])
    power = np.array([[0.2, 0.2], [0.1, 0.05]])
    c = energy.comm_energy(gamma, bits, rates, power)
    assert c[0] == 0.0
    assert c[1] == pytest.approx(0.1 * 1e6 / 4e6 + 0.05 * 1e6 / 2e6)


def test_fifo_by_hand():
    # arrivals 0.3, 0.1, 0.2 with services 0.1, 0.2, 0.05 → order 1, 2, 0
    fin, wait = queues.fifo(np.array([0.3, 0.1, 0.2]), np.array([0.1, 0.2, 0.05]))
    # task1: 0.1 → 0.3; task2 arrives 0.2, waits until 0.3 → 0.35; task0 arrives 0.3, waits → 0.45
    assert fin.tolist() == pytest.approx([0.45, 0.3, 0.35])
    assert wait.tolist() == pytest.approx([0.05, 0.0, 0.1])
    # idle server: no waiting
    fin, wait = queues.fifo(np.array([0.0, 1.0]), np.array([0.1, 0.1]))
    assert wait.tolist() == [0.0, 0.0] and fin.tolist() == pytest.approx([0.1, 1.1])


def _problem(bits, rates, assoc, deadline=1.0, e_flight=0.0):
    m = len(bits)
    return OffloadProblem(bits=np.asarray(bits, float), deadline_s=np.full(m, deadline), rates=np.asarray(rates, float),
                          power_w=np.full((m, 2), 0.2), assoc=np.asarray(assoc), n_uavs=max(1, int(np.max(assoc)) + 1),
                          e_flight=e_flight)


def test_simulate_completion_time_slack_and_success_by_hand():
    prob = _problem([1e6, 2e6, 0.0], [[2e6, 4e6], [1e6, 0.0], [1e6, 1e6]], [0, -1, -1])
    gamma = np.array([[0.2, 0.4, 0.4], [0.0, 0.0, 1.0], [1.0, 0.0, 0.0]])
    out = queues.simulate(prob, gamma, CFG)
    # vehicle 0: local 0.2 Mb → 0.4 s; UAV: 0.4 Mb / 4 Mb/s = 0.1 s + 0.4e9/5e9 = 0.08 → 0.18 s
    assert out.t_local[0] == pytest.approx(0.4)
    assert out.t_uav[0] == pytest.approx(0.18)
    # BS: v0 arrives 0.2 s (0.4 Mb at 2 Mb/s), v1 arrives 2.0 s; services 0.4/9 and 2/9 s
    assert out.t_bs[0] == pytest.approx(0.2 + 0.4 / 9)
    assert out.t_bs[1] == pytest.approx(2.0 + 2 / 9)
    assert out.t_total[0] == pytest.approx(0.4)
    assert out.success.tolist() == [True, False, False]
    assert out.xi[1] == pytest.approx(2.0 + 2 / 9 - 1.0)
    assert out.active.tolist() == [True, True, False]
    assert out.normalized_delay == pytest.approx(0.4 + 2.0 + 2 / 9)


def test_objective_weights():
    t = np.array([0.5, 1.5])
    obj, norm, xi = energy.objective(t, np.ones(2), np.array([True, True]), 100.0, CFG)
    assert norm == pytest.approx(2.0)
    assert xi.tolist() == pytest.approx([0.0, 0.5])
    assert obj == pytest.approx(1 * 2.0 + 0.001 * 100.0 + 5 * 0.5)


def test_links_shapes_and_unassociated_g2a():
    veh = np.array([[50.0, 50.0], [250.0, 250.0]])
    uav = np.array([[50.0, 50.0, 60.0]])
    links = compute_links(np.array([0, 1]), veh, np.array([1.0, 1.0]), uav, ShadowState(), CFG, np.random.default_rng(0))
    assert links.gain_db.shape == (2, 2, 55)
    assert links.assoc.tolist() == [0, -1]
    assert np.all(links.gain_db[1, 1] < -200)
    assert np.isnan(links.g2a_pathloss_db[1])
