"""The Bode example (examples/linearize/bode.py): single_link from hub.torque to the tip.
Its first bending frequency is the clamped-hub beam's with the rotor and the payload,
between the pinned-free and clamped-free limits of the bare link, and the link's
damping gives the mode the ratio d omega / 2."""
import math
import sys


from support.models import ROOT

sys.path.insert(0, str(ROOT / "examples" / "linearize"))
import bode as example  # noqa: E402


def test_bode_example(tmp_path, monkeypatch):
    m, lm = example.linear_model()
    assert lm.input_names == ["hub.torque"] and lm.output_names == example.OUTPUTS
    modes = [mode for mode in lm.modes() if mode.frequency_hz > 0]
    b = m.scene.beams["link"]
    w = 2 * math.pi * modes[0].frequency_hz
    unit = math.sqrt(b.EI / (b.mass / b.length * b.length ** 4))
    assert 1.875 ** 2 * unit < w < 3.927 ** 2 * unit
    assert abs(modes[0].damping_ratio / (example.PLANT["link.damping"] * w / 2) - 1) < 1e-6
    # below the first resonance the tip follows the rigid rotation: |H| ~ L / (J w^2)
    H = lm.frequency_response([0.05 * w])[0, 0, 0]
    J = 5.86e-4 + b.mass * b.length ** 2 / 3 + 0.02 * b.length ** 2
    assert abs(abs(H) * J * (0.05 * w) ** 2 / b.length - 1) < 0.01
    png = tmp_path / "bode.png"
    monkeypatch.setattr(sys, "argv", ["bode.py", "--plot", str(png)])
    example.main()
    assert png.stat().st_size > 10000


def test_the_fmu_alone_gives_the_same_matrices():
    """examples/linearize/from_fmu.py: A, B, C, D from the FMU's directional derivatives at
    its initial state equal model.linearize's (both are the analytic tangent and the same
    central differences, at the same state): within 1e-9 of the largest entry."""
    import numpy as np

    import model
    from support.fmu import fmu_path
    import from_fmu
    A, B, C, D, names = from_fmu.fmu_matrices(fmu_path("single_link"))
    lm = model.linearize(model.assemble(model.load_scene(ROOT / "scenes" / "single_link.toml")),
                         inputs=[from_fmu.INPUT], outputs=from_fmu.OUTPUTS)
    n = len(lm.state_names)
    assert names[:n] == lm.state_names and names[n:] == ["energy.input_work",
                                                          "energy.dissipated"]
    for ours, theirs in ((A[:n, :n], lm.A), (B[:n], lm.B), (C[:, :n], lm.C), (D, lm.D)):
        assert np.max(np.abs(ours - theirs)) <= 1e-9 * max(np.max(np.abs(theirs)), 1e-300)
