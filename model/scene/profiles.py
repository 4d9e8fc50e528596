"""Prescribed hub motions for motion joints.

spin_up: the Kane-Ryan-Banerjee (1987) / Simo-Vu-Quoc (1986) spin-up manoeuvre,
theta(t) = (Omega/T) (t^2/2 + (T/(2 pi))^2 (cos(2 pi t/T) - 1)) for t <= T, then
Omega (t - T/2): the rate rises smoothly from 0 to Omega over T and stays there.
"""
import math

import numpy as np


def spin_up(t, omega, period=15.0):
    """Hub angle, rate and acceleration at times t (array) of the spin-up manoeuvre."""
    t = np.asarray(t, dtype=float)
    w = 2.0 * math.pi / period
    ramp = t <= period
    angle = np.where(ramp, omega / period * (t ** 2 / 2 + (np.cos(w * t) - 1) / w ** 2),
                     omega * (t - period / 2))
    rate = np.where(ramp, omega / period * (t - np.sin(w * t) / w), omega)
    acc = np.where(ramp, omega / period * (1 - np.cos(w * t)), 0.0)
    return angle, rate, acc


def spin_up_signals(t_end, omega, period=15.0, joint="joint1", step=1e-3):
    """The spin-up manoeuvre of a motion joint as input signals (angle, rate and
    acceleration sampled every ``step``), for model.simulate."""
    from .inputs import InputSignals
    t = np.arange(0.0, t_end + 1e-9, step)
    angle, rate, acc = spin_up(t, omega, period)
    return InputSignals(t, {f"{joint}.angle": angle, f"{joint}.rate": rate,
                            f"{joint}.acceleration": acc})


def swing_torques(t_end=2.0, step=1e-3):
    """two_link_torque's reference excitation (20 sin 3t and -8 cos 5t N m on its two
    joints): the torques the which-settings figures of docs/integrators.md and the
    accuracy watchdog's checks are measured with."""
    from .inputs import InputSignals
    t = np.arange(0.0, t_end + 1e-9, step)
    return InputSignals(t, {"joint1.torque": 20 * np.sin(3 * t),
                            "joint2.torque": -8 * np.cos(5 * t)})
