"""The compiled headless path (moto_sim.core.fast) against the Python model, the reference.

Two levels: the restated physics (residual f, tyres, road, virtual rider, finite-difference
Jacobian) is compared with the Python functions on random states, bit for bit where the
arithmetic is the same; whole runs are compared channel by channel in several scenarios. The
runs cannot agree bit for bit (the LU factorisation and the dense products round differently),
so the Newton iterates differ at round-off, which the convergence tests can turn into an extra
iteration now and then: the runs are compared with a tight Newton tolerance (1e-12), where that
difference is at round-off, and at the default tolerance with a looser bound.
"""

import math
import types

import numpy as np
import pytest

from moto_sim.config import config_dir, load_scenario
from moto_sim.core import fast
from moto_sim.core.simulation import Simulation, run

SCENARIOS = config_dir() / 'scenarios'
DLC = SCENARIOS / 'paper_dlc.yaml'
RIDE = SCENARIOS / 'straight_class_a.yaml'
TIGHT = 'integrator.tol=1e-12'
# max |x_fast - x_ref| / max |x_ref| over these channels is held to the tightest bound; the
# longitudinal slip (a difference of nearly equal speeds) and the forces that follow it amplify
# round-off by ~1e4 and get a looser one
SLIP = ('tire/front/kappa', 'tire/front/fx', 'tire/rear/kappa', 'tire/rear/fx')


def agreement(fast_ch: dict, ref_ch: dict, skip=()) -> tuple[float, str]:
    """Largest max|x_fast - x_ref| / max|x_ref| over the channels (absolute for zero channels)."""
    worst, name = 0.0, ''
    for key, ref in ref_ch.items():
        if key in skip:
            continue
        scale = float(np.max(np.abs(ref)))
        err = float(np.max(np.abs(fast_ch[key] - ref))) / (scale if scale > 0.0 else 1.0)
        if err > worst:
            worst, name = err, key
    return worst, name


def compare(overrides: list[str], path=DLC, state_tol=1e-9, slip_tol=1e-6):
    sc = load_scenario(path, overrides)
    ref = run(sc)
    res = fast.FastSimulation(sc).run()
    assert list(res.channels) == list(ref.channels)
    assert res.end_reason == ref.end_reason
    assert len(res.channels['t']) == len(ref.channels['t'])
    assert res.stats['steps'] == ref.stats['steps']
    assert abs(res.stats['newton_iterations'] - ref.stats['newton_iterations']) <= max(
        3, 1e-3 * ref.stats['newton_iterations'])
    np.testing.assert_array_equal(res.channels['t'], ref.channels['t'])
    worst, name = agreement(res.channels, ref.channels, skip=SLIP)
    assert worst <= state_tol, (name, worst)
    worst, name = agreement({k: res.channels[k] for k in SLIP if k in ref.channels},
                            {k: ref.channels[k] for k in SLIP if k in ref.channels})
    assert worst <= slip_tol, (name, worst)
    return res, ref


# -- the restated physics, on random states -------------------------------------------------------
@pytest.fixture(scope='module')
def dlc():
    return fast.FastSimulation(load_scenario(DLC, ['maneuver.duration=0.01']))


def random_states(fs, rng, count):
    base = fs.sim.state
    mdl = fs.sim.model
    for _ in range(count):
        q = base.q + rng.normal(size=fs.n) * 1e-2
        v = base.v + rng.normal(size=fs.n) * 1e-1
        a = base.a + rng.normal(size=fs.n)
        q[mdl.X] = rng.uniform(-50.0, 200.0)
        q[mdl.PHI] = rng.uniform(-0.6, 0.6)
        q[mdl.PSI] = rng.uniform(-0.5, 0.5)
        yield q, v, a


def test_residual_is_bit_identical(dlc):
    """f(q, v, a): the same expressions in the same order give the same floats."""
    rng = np.random.default_rng(1)
    mdl = dlc.sim.model
    state, work = dlc._fresh()
    sf = state[4]
    m = dlc._model
    for q, v, a in random_states(dlc, rng, 300):
        steer, torque = rng.uniform(-0.3, 0.3), rng.uniform(-50.0, 200.0)
        guess = [1500.0 + rng.normal() * 100.0, 1400.0 + rng.normal() * 100.0]
        mdl.set_inputs(steer, torque)
        mdl._normal_guess = list(guess)
        forces = mdl.forces(q, v, a)
        mdl._normal_guess = list(guess)
        sf[fast.S_STEER], sf[fast.S_TORQUE] = steer, torque
        sf[fast.S_GUESS_F], sf[fast.S_GUESS_R] = guess
        ref = mdl.residual(q, v, a)
        fast._residual(m.mp, m.rg, m.tp, m.rc, m.rp, m.mass_z, m.holds, m.smooth, m.iset, sf, q,
                       v, a, fast._TIRES_BOTH, work.ts, work.f, work.work)
        np.testing.assert_array_equal(work.f, ref)
        assert [sf[fast.S_GUESS_F], sf[fast.S_GUESS_R]] == mdl._normal_guess
        for i, tire in enumerate((forces.front, forces.rear)):
            assert (work.ts[i, fast.T_FX], work.ts[i, fast.T_FY], work.ts[i, fast.T_N],
                    work.ts[i, fast.T_ALPHA], work.ts[i, fast.T_KAPPA]) == (
                tire.fx, tire.fy, tire.normal, tire.alpha, tire.kappa)


def test_road_and_rider_are_bit_identical(dlc):
    rng = np.random.default_rng(2)
    m = dlc._model
    road = dlc.sim.road
    for x in rng.uniform(-3000.0, 5000.0, 500):
        assert fast._road(m.rc, m.rp, x) == road.height_and_slope_scalar(x)
    rider = dlc.sim.rider
    work = np.zeros(10)
    sf = dlc._initial[4].copy()
    assert sf[fast.S_SPEED_REF] == dlc.sim.speed_ref
    for q, v, _ in random_states(dlc, rng, 300):
        steer, roll_ref, torque = fast._rider(m.mp, m.rg, m.holds, m.smooth, m.iset, sf, q, v,
                                              work)
        assert (steer, roll_ref) == rider.steer(q, v)
        assert torque == rider.drive_torque(q, v, dlc.sim.speed_ref)


@pytest.mark.parametrize('assist', [True, False])
def test_command_steering_is_bit_identical(assist):
    """The steering command with and without the balance assist, and a speed command."""
    sc = load_scenario(SCENARIOS / 'paper_dlc.yaml', ['maneuver.duration=1'])
    fs = fast.FastSimulation(sc, steering='command', balance_assist=assist)
    m, sim = fs._model, fs.sim
    sf = fs._initial[4].copy()
    rng = np.random.default_rng(4)
    for q, v, _ in random_states(fs, rng, 200):
        cmd, speed = rng.uniform(-0.5, 0.5), rng.uniform(5.0, 15.0)
        sf[fast.S_CMD_STEER], sf[fast.S_SPEED_REF] = cmd, speed
        sim.commands.steer, sim.commands.speed = cmd, speed
        sim._apply_inputs(q, v)
        assert fast._inputs(m.mp, m.rg, m.holds, m.smooth, m.iset, sf, q, v, np.zeros(10)) == (
            sim.steer, sim.roll_ref, sim.drive_torque)


def test_finite_difference_jacobian(dlc):
    """The same columns and steps. The reference carries the noise of the tyre-load Newton (its
    forces are those of the last iterate, within 1e-12 (1 + P) ~ 5e-9 N of the root) divided by
    the step (1e-7): up to ~0.05 in any entry, even in columns that cannot change the tyres, which
    are exact here (a column re-solves only the tyres it changes)."""
    rng = np.random.default_rng(3)
    mdl = dlc.sim.model
    m = dlc._model
    state, w = dlc._fresh()
    sf = state[4]
    for q, v, a in random_states(dlc, rng, 5):
        mdl.set_inputs(sf[fast.S_STEER], sf[fast.S_TORQUE])
        mdl._normal_guess = [sf[fast.S_GUESS_F], sf[fast.S_GUESS_R]]
        ref = mdl.jacobian(q, v, a, mdl.residual(q, v, a))
        fast._residual(m.mp, m.rg, m.tp, m.rc, m.rp, m.mass_z, m.holds, m.smooth, m.iset, sf, q,
                       v, a, fast._TIRES_BOTH, w.ts, w.f, w.work)
        fast._fd_jacobian(m.mp, m.rg, m.tp, m.rc, m.rp, m.mass_z, m.holds, m.smooth, m.iset,
                          m.fd, sf, q, v, a, w.f, w.ts, w.ts1, w.f1, w.xp, w.work, w.jq, w.jv,
                          w.ja)
        for got, want in zip((w.jq, w.jv, w.ja), ref, strict=True):
            scale = np.max(np.abs(want), axis=0)
            assert np.all(np.abs(got - want) <= 1e-6 * scale + 0.1)


# -- whole runs -----------------------------------------------------------------------------------
def test_paper_lane_change_12dof_newmark():
    """The paper's coupled run (12-DOF rider, Newmark, class A, virtual rider), first 1.5 s."""
    compare(['maneuver.duration=1.5', TIGHT])


def test_default_tolerance():
    """At the default Newton tolerance the runs differ at that tolerance's level."""
    compare(['maneuver.duration=1.0'], state_tol=1e-6, slip_tol=1e-4)


@pytest.mark.parametrize('rider', ['rigid', '8dof'])
def test_other_riders(rider):
    compare([f'rider={rider}', 'maneuver.duration=0.8', TIGHT])


@pytest.mark.parametrize('start', ['constant', 'taylor'])
def test_quadratic_newmark(start):
    compare(['integrator.method=quadratic_newmark', f'integrator.start={start}',
             'maneuver.duration=0.8', TIGHT])


def test_smooth_road_and_slower_control():
    compare(['road.class=smooth', 'maneuver.control_rate=100', 'maneuver.jacobian_steps=5',
             'maneuver.duration=0.8', TIGHT])


def test_lane_change_through_the_gates():
    """The lane change itself (the rider leans and counter-steers): a short run-in."""
    res, _ = compare(['maneuver.run_in=5', 'maneuver.duration=3.0', TIGHT], state_tol=1e-8,
                     slip_tol=1e-5)
    assert np.max(np.abs(res.channels['roll'])) > 0.2


def test_wheel_lift_off_coupled():
    """Class D at 20 m/s: both tyres leave the ground now and then."""
    res, _ = compare(['road.class=D', 'maneuver.type=straight', 'maneuver.speed=20',
                      'maneuver.duration=1.0', TIGHT], state_tol=1e-8, slip_tol=1e-5)
    assert np.sum(res.channels['tire/front/fz'] == 0.0) + np.sum(
        res.channels['tire/rear/fz'] == 0.0) > 10


def test_capsize_end():
    """Without the lean loop the motorcycle capsizes: the run ends as the reference's does."""
    res, _ = compare(['maneuver.balance=false', 'maneuver.duration=8', TIGHT], state_tol=1e-7,
                     slip_tol=1e-4)
    assert res.end_reason.startswith('capsize')


def test_airborne_end():
    """A wheel off the ground longer than limits.max_airborne ends the run (coupled and ride)."""
    for path, model in ((DLC, 'coupled'), (RIDE, 'ride')):
        res, _ = compare([f'model={model}', 'road.class=D', 'maneuver.type=straight',
                          'maneuver.speed=20', 'maneuver.duration=2', 'limits.max_airborne=0.01',
                          TIGHT], path=path, state_tol=1e-8, slip_tol=1e-5)
        assert res.end_reason.startswith('wheel lift-off')


@pytest.mark.parametrize('road', ['A', 'D'])
def test_ride_model(road):
    """The ride-only model: linear steps, and lift-off on class D at 20 m/s."""
    res, _ = compare([f'road.class={road}', 'maneuver.speed=20', 'maneuver.duration=1.5'],
                     path=RIDE, state_tol=1e-10, slip_tol=0.0)
    lifted = np.sum(res.channels['tire/front/fz'] == 0.0) + np.sum(
        res.channels['tire/rear/fz'] == 0.0)
    assert (lifted > 10) == (road == 'D')


@pytest.mark.parametrize('assist', [True, False])
def test_stepping_with_commands_equals_the_python_model(assist):
    """snapshot() + advance() in blocks, with a steering command that changes between blocks
    and a speed command, to the end of the run inside a block: the node's use of the compiled
    model."""
    sc = load_scenario(DLC, ['maneuver.duration=0.5', TIGHT])
    sims = [Simulation(sc, steering='command', balance_assist=assist),
            fast.FastSimulation(sc, steering='command', balance_assist=assist)]
    blocks = [[sim.snapshot()] for sim in sims]
    for k in range(60):
        for sim, out in zip(sims, blocks, strict=True):
            sim.commands.steer = 0.02 * math.sin(0.3 * k)
            sim.commands.speed = 10.0 if k < 30 else 11.0
            if not out[-1].end:
                out.append(sim.advance(10 if k % 7 else 3))
    ref, res = ({key: np.concatenate([b.channels[key] for b in out]) for key in out[0].channels}
                for out in blocks)
    assert list(res) == list(ref)
    np.testing.assert_array_equal(res['t'], ref['t'])
    assert [b.end for b in blocks[1]] == [b.end for b in blocks[0]]
    assert blocks[0][-1].end == 'duration' and blocks[0][-1].rows < 10  # inside its block
    assert len(ref['t']) == 501
    worst, name = agreement(res, ref, skip=SLIP)
    assert worst <= 1e-9, (name, worst)
    assert np.ptp(ref['steer']) > 0.01 and ref['u'][-1] > 10.1  # the commands did act
    assert sims[1].solver_stats()['steps'] == sims[0].solver_stats()['steps'] == 500


def test_run_is_repeatable_and_reports_progress():
    fs = fast.FastSimulation(load_scenario(DLC, ['maneuver.duration=2.0']))
    seen = []
    first = fs.run(progress=seen.append)
    second = fs.run()
    assert seen and seen[-1] == pytest.approx(2.0)
    for key, values in first.channels.items():
        np.testing.assert_array_equal(values, second.channels[key])


# -- continuous control and the first-order form (work-precision study) ---------------------------
def continuous_reference(overrides):
    """The Python model with the virtual rider evaluated inside every evaluation of f."""
    from moto_sim.core.simulation import Simulation

    sim = Simulation(load_scenario(DLC, overrides))
    model, rider, speed = sim.model, sim.rider, sim.speed_ref
    plain = model.residual

    def residual(self, q, v, a):
        steer, _ = rider.steer(q, v)
        self.set_inputs(steer, rider.drive_torque(q, v, speed))
        return plain(q, v, a)

    model.residual = types.MethodType(residual, model)
    sim._apply_inputs = lambda q, v: None
    return sim


def test_continuous_control():
    overrides = ['maneuver.run_in=5', 'maneuver.duration=0.5', TIGHT]
    sim = continuous_reference(overrides)
    fs = fast.FastSimulation(load_scenario(DLC, overrides), continuous_control=True)
    res = fs.run()
    _, Q, _, A, _ = fs.trajectory
    for k in range(len(Q) - 1):
        sim.step()
        np.testing.assert_allclose(Q[k + 1], sim.state.q, rtol=0, atol=1e-12)
        np.testing.assert_allclose(A[k + 1], sim.state.a, rtol=0,
                                   atol=1e-6 * np.max(np.abs(sim.state.a)))
    assert res.channels['steer'][-1] == pytest.approx(sim.rider.steer(sim.state.q,
                                                                      sim.state.v)[0])


def test_first_order_form():
    """y' = (v, a(q, v)) at the initial state: the initial accelerations of the Python model."""
    fs = fast.FastSimulation(load_scenario(DLC, ['maneuver.duration=0.1']),
                             continuous_control=True)
    y0, rhs, split = fs.ode()
    q, v, a = split(y0)
    state = fs.sim.state
    np.testing.assert_array_equal(q, state.q)
    np.testing.assert_allclose(v, state.v, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(a, state.a, rtol=0, atol=1e-9 * np.max(np.abs(state.a)))
    dy = rhs(0.0, y0)
    assert dy.shape == y0.shape and np.all(np.isfinite(dy))
    with pytest.raises(ValueError):
        fast.FastSimulation(load_scenario(DLC, ['maneuver.duration=0.1'])).ode()


def test_cache_dir_not_in_the_sources():
    """Compiled code goes to NUMBA_CACHE_DIR, the virtual environment or the user cache."""
    cache = fast.cache_dir().resolve()
    tree = config_dir().parent.resolve()
    assert tree not in cache.parents or '.venv' in cache.relative_to(tree).parts
