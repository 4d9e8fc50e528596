"""The Bode plot of single_link from its motor torque ``hub.torque`` to the tip: the
linear model of model.linearize about the link at rest, its modes, and its frequency
response.

    python examples/linearize/bode.py [--plot single_link_bode.png]

The hub is free to turn (a torque input, no gravity: the horizontal plane), so the
response of the tip's transverse motion (``link.tip.y``) starts as the rigid rotation,
falling at -40 dB/decade; the link's bending modes are its resonances, with no
anti-resonance between them, and its phase falls by 180 deg at each: the
right-half-plane zeros of a non-collocated output, the classic limit of tip feedback
on flexible arms. The flexural tip displacement (the tip relative to the tangent at the
hub, ``link.flex.displacement``) has no rigid part: flat below the first resonance,
with an anti-resonance after each.

The scene has no structural damping; the example gives the link a little
(stiffness-proportional, ``link.damping``), so that the resonances are finite: a mode
at omega gets the damping ratio damping x omega / 2.

from_fmu.py beside this file gets the same matrices from the FMU alone, through its Model
Exchange interface and its directional derivatives.
"""
import argparse
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
ROOT = HERE.parents[1]

PLANT = {"link.damping": 1e-4}  # s
INPUT = "hub.torque"
OUTPUTS = ["link.tip.y", "link.flex.displacement"]


def linear_model(settings=PLANT):
    """The linear model of single_link about its static equilibrium (at rest, straight)."""
    import model
    m = model.assemble(model.load_scene(ROOT / "scenes" / "single_link.toml",
                                        overrides=settings))
    return m, model.linearize(m, inputs=[INPUT], outputs=OUTPUTS, equilibrium=True)


def main():
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--plot", default=str(HERE / "single_link_bode.png"))
    a = p.parse_args()
    from flexbeam_tools.plotting import plot_bode
    m, lm = linear_model()
    print(f"{len(lm.state_names)} states; the slowest modes:")
    for mode in lm.modes(5):
        print(f"  {mode.frequency_hz:9.4f} Hz  damping ratio {mode.damping_ratio:.2e}  "
              f"{mode.node} moves most")
    flexible = [mode.frequency_hz for mode in lm.modes() if mode.frequency_hz > 0]
    plot_bode(a.plot, lm, [(INPUT, y) for y in OUTPUTS],
              frequencies=np.geomspace(flexible[0] / 20, 60 * flexible[0], 2000),
              title="single_link: hub torque to the tip (link damping 1e-4 s)")
    print(f"wrote {a.plot}")


if __name__ == "__main__":
    main()
