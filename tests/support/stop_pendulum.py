"""The rigid pendulum striking an end stop, shared by tests/world/test_stops.py and
benchmarks/studies/stops.py: one stiff link of 1 kg and 1 m on 2 elements, pinned to the
ground by a free joint, without gravity, swinging at a given rate into a stop of
100 N.m/rad. Its first bending and axial modes (~1500 rad/s) are 90 times the stop's
17 rad/s, so it strikes the stop as a rigid body of J = 1/3 kg.m2."""
import copy

import numpy as np

import model
from model.run.simulation import Simulation

PENDULUM = {"name": "stop_pendulum", "gravity": 0.0,
            "solver": {"method": "rk4", "dt": 1e-4},
            "beams": {"link": {"length": 1.0, "mass": 1.0, "EI": 1e4, "EA": 1e6,
                               "elements": 2}},
            "joints": {"pin": {"type": "free", "at": [0.0, 0.0], "child": "link.start",
                               "angle0": 0.0, "limit_max": 0.1, "limit_stiffness": 100.0}}}
K_STOP, RATE0, LIMIT = 100.0, 1.0, 0.1
SAMPLE = 1e-3  # s between outputs


def pendulum(law=None, method="rk4", **joint):
    raw = copy.deepcopy(PENDULUM)
    raw["solver"]["method"] = method
    raw["joints"]["pin"].update(law or {}, **joint)
    return model.assemble(model.scene_from_dict(raw))


def swing(m, duration, dt=None, rate=None):
    """The pendulum started turning about the pin at ``rate`` (default RATE0): per sample
    the time, the chord angle, the joint angle, the stop's torque, the kinetic energy, the
    energy balance and the dissipated energy."""
    sim = Simulation(m, dt=dt)
    q = sim.state[m.slice_q][:2 * m.arrays.n_free].reshape(-1, 2)
    rate = RATE0 if rate is None else rate
    v = np.empty(m.slice_v.stop - m.slice_v.start)
    v[:q.size] = (rate * np.column_stack([-q[:, 1], q[:, 0]])).ravel()
    v[q.size:] = rate * m.arrays.e_n  # an elastic joint's motor, its spring relaxed
    sim.set_initial_state(v=v)
    i = sim.output_index
    names = ["link.chord_angle", "pin.angle", "pin.limit.torque", "energy.kinetic"]
    rows = []
    for k in range(int(round(duration / SAMPLE)) + 1):
        if k:
            sim.advance(k * SAMPLE)
        o = sim.outputs
        balance = o[i["energy.total"]] - sim.energy0 - o[i["energy.input_work"]] + \
            o[i["energy.dissipated"]]
        rows.append([sim.time] + [o[i[n]] for n in names] +
                    [balance, o[i["energy.dissipated"]]])
    return sim, np.array(rows)


def rate_over(rows, t0, t1):
    """The chord angle's rate fitted over [t0, t1]."""
    inside = (rows[:, 0] >= t0) & (rows[:, 0] <= t1)
    return np.polyfit(rows[inside, 0], rows[inside, 1], 1)[0]
