"""Tip accelerometers: ``tip_acceleration = true`` on a beam gives
<beam>.tip.acceleration.x, .y, the end node's acceleration at the output time."""
import tomllib

import numpy as np
import pytest

import model
from support.models import SCENES, from_dict


def falling_link(**beam):
    """single_link in a vertical plane: the link starts horizontal and falls on its hub."""
    raw = tomllib.loads((SCENES / "single_link.toml").read_text())
    raw["gravity"] = 9.81
    raw["beams"]["link"].update(beam)
    return raw


def test_tip_acceleration_is_the_second_difference_of_the_tip_position():
    m = from_dict(falling_link(tip_acceleration=True))
    h = 2e-5
    t, rows, sim = model.simulate(m, 0.05, dt=h / 4, interval=h)
    o = sim.output_index
    for axis in "xy":
        x = rows[:, o[f"link.tip.{axis}"]]
        second = (x[2:] - 2 * x[1:-1] + x[:-2]) / h ** 2
        measured = rows[1:-1, o[f"link.tip.acceleration.{axis}"]]
        # measured 3e-6 (x) and 1.5e-4 (y) m/s2 against ~10 m/s2: the difference's own
        # h^2 error on the link's vibration
        assert np.max(np.abs(second - measured)) < 1e-3
    assert np.min(rows[:, o["link.tip.acceleration.y"]]) < -5.0  # m/s2: it falls
    # the payload sits on the tip without an offset: the same acceleration
    np.testing.assert_allclose(rows[:, o["link.tip.acceleration.y"]],
                               rows[:, o["payload.acceleration.y"]], rtol=0, atol=1e-9)


def test_tip_acceleration_exists_only_where_asked_and_is_checked():
    names = model.Simulation(from_dict(falling_link())).output_names
    assert not [n for n in names if "tip.acceleration" in n]
    with pytest.raises(model.SceneError, match=r"tip_acceleration = 'yes' is not true or false"):
        from_dict(falling_link(tip_acceleration="yes"))
