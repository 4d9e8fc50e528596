"""LinearModel.to_control(): python-control's state space of a linear model (single_link
from the hub torque to the hub and the tip, the Bode example's model): the same
frequency response as LinearModel.frequency_response, the names carried, and without
python-control an ImportError that gives the install line."""
import sys

import numpy as np
import pytest

import model
from support.models import load

control = pytest.importorskip("control")

OUTPUTS = ["hub.angle", "link.tip.y", "link.flex.displacement"]


@pytest.fixture(scope="module")
def lm():
    return model.linearize(load("single_link", **{"link.damping": 1e-4}),
                           inputs=["hub.torque"], outputs=OUTPUTS, equilibrium=True)


def test_the_frequency_response_is_the_models(lm):
    sys_ = lm.to_control(name="arm")
    # below, between and above the first two bending modes (10.2 and 29.5 Hz)
    omega = 2 * np.pi * np.array([0.5, 10.0, 20.0, 60.0])
    ours = lm.frequency_response(omega)
    theirs = np.moveaxis(sys_.frequency_response(omega).complex, -1, 0)
    # the same matrices and the same linear solve: round-off of the near-resonant
    # solve (10 Hz is 2 % off the first mode, |H| ~ 40 x its neighbours)
    np.testing.assert_allclose(theirs, ours, rtol=1e-9, atol=0)


def test_the_names_are_carried(lm):
    sys_ = lm.to_control(name="arm")
    assert sys_.name == "arm"
    assert sys_.state_labels == lm.state_names
    assert sys_.input_labels == ["hub_torque"]
    assert sys_.output_labels == ["hub_angle", "link_tip_y", "link_flex_displacement"]


def test_without_python_control_the_error_gives_the_install_line(lm, monkeypatch):
    monkeypatch.setitem(sys.modules, "control", None)  # import control raises ImportError
    with pytest.raises(ImportError, match=r'pip install "flexbeam-fmu\[control\]"'):
        lm.to_control()
