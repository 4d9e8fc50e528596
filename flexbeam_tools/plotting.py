"""The pictures: of a run (tip paths, flexural tip displacements, energies: on plain
columns, name -> array, so that it serves the command line and FMU results alike) and of
a linear model (mode shapes, Bode plots). matplotlib is imported on use."""
import math

import numpy as np

from model import LinearizeError


def plot_run(path, title, time, columns):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    beams = [n[:-len(".tip.x")] for n in columns if n.endswith(".tip.x")]
    fig, (ax_path, ax_flex, ax_energy) = plt.subplots(1, 3, figsize=(15, 4.5))
    for beam in beams:
        ax_path.plot(columns[f"{beam}.tip.x"], columns[f"{beam}.tip.y"], label=f"{beam} tip")
        ax_flex.plot(time, 1e3 * columns[f"{beam}.flex.displacement"], label=beam)
    ax_path.set(xlabel="X [m]", ylabel="Y [m]", title=f"{title}: tip paths")
    ax_path.set_aspect("equal", adjustable="datalim")
    ax_path.legend()
    ax_flex.set(xlabel="time [s]", ylabel="flexural tip displacement [mm]",
                title="tip relative to the tangent at the root")
    ax_flex.legend()
    for name in ("kinetic", "elastic", "gravity", "total", "input_work", "dissipated"):
        key = f"energy.{name}"
        if key in columns:
            ax_energy.plot(time, columns[key], label=name)
    ax_energy.set(xlabel="time [s]", ylabel="energy [J]", title="energies")
    ax_energy.legend()
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


# -- linear models (model.linearize) ----------------------------------------------------
def plot_modes(path, model, lm, count=4, where=None):
    """The arm at the operating point (``where`` names it in the title) and its ``count``
    slowest flexible modes (rigid-body modes left out), each drawn as the arm displaced
    along its shape."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    modes = [m for m in lm.modes() if m.frequency_hz > 0][:count]
    if not modes:
        raise LinearizeError("the linear model has no flexible mode to draw")
    nf = model.arrays.n_free
    x = lm.nodes
    size = float(np.ptp(x, axis=0).max()) or 1.0
    fig, axes = plt.subplots(1, len(modes), figsize=(3.6 * len(modes), 3.8), squeeze=False)
    for ax, m in zip(axes[0], modes):
        shape = np.zeros_like(x)
        s = m.shape.real[:2 * nf].reshape(-1, 2)  # the nodes (the motor angles follow)
        shape[:nf] = 0.15 * size * s / max(np.abs(s).max(), 1e-300)
        for nodes in model.topology.beam_nodes:
            ax.plot(x[nodes, 0], x[nodes, 1], color="0.75", lw=2)
            ax.plot(x[nodes, 0] + shape[nodes, 0], x[nodes, 1] + shape[nodes, 1], "o-",
                    ms=2.5, lw=1.5)
        ax.set_title(f"{m.frequency_hz:.4g} Hz, zeta {m.damping_ratio:.2g}\n{m.node} moves most",
                     fontsize=9)
        ax.set_aspect("equal", adjustable="datalim")
        ax.axis("off")
    fig.suptitle(f"{model.scene.name}: mode shapes at {where or f't = {lm.time:g} s'} "
                 f"(grey: the operating point)")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def plot_bode(path, lm, pairs, frequencies=None, title=""):
    """Magnitude and phase of the responses of ``pairs`` ((input, output) names) over
    ``frequencies`` [Hz] (default: a decade below the slowest flexible mode to three
    times the fourth)."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    if frequencies is None:
        flex = [m.frequency_hz for m in lm.modes() if m.frequency_hz > 0]
        if not flex:
            raise LinearizeError("the linear model has no flexible mode: give frequencies")
        frequencies = np.geomspace(flex[0] / 10, 3 * flex[min(3, len(flex) - 1)], 2000)
    H = lm.frequency_response(2 * math.pi * np.asarray(frequencies))
    fig, (ax_m, ax_p) = plt.subplots(2, 1, figsize=(8, 6.5), sharex=True)
    for u, y in pairs:
        h = H[:, lm.output_names.index(y), lm.input_names.index(u)]
        ax_m.semilogx(frequencies, 20 * np.log10(np.abs(h)), label=f"{u} -> {y}")
        ax_p.semilogx(frequencies, np.degrees(np.unwrap(np.angle(h))))
    ax_m.set(ylabel="magnitude [dB]", title=title or "frequency response")
    ax_m.grid(True, which="both", alpha=0.3)
    ax_m.legend()
    ax_p.set(xlabel="frequency [Hz]", ylabel="phase [deg]")
    ax_p.grid(True, which="both", alpha=0.3)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


