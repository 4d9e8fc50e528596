"""The pictures: of a run (the arm at six instants over its tip paths, the inputs, the
flexural displacements, the energy balance; an animation of the arm: on plain columns,
name -> array, so that they serve the command line and FMU results alike) and of a
linear model (mode shapes, an animated mode, Bode plots). matplotlib is imported on use.

The arm is drawn from the outputs alone: each beam's tip, chord angle and flexural
displacement and slope at the tip give its chord and the cubic on its end tangents
(the shape of one Hermite element on the whole beam), whose deflection from the chord
is drawn ``magnify`` times larger, the chord kept, so that the joints stay joined.
"""
import math

import numpy as np

from model import LinearizeError

#: the deflection a drawing magnifies to by default: 5 % of the arm's size
VISIBLE = 0.05
SHAPE_POINTS = 25  # per beam


def _pyplot():
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    return plt


def beams_of(columns):
    """The beams whose tips are among the columns, in order."""
    return [n[:-len(".tip.x")] for n in columns if n.endswith(".tip.x")]


def default_magnify(columns, lengths):
    """The magnification that makes the largest flexural displacement VISIBLE of the
    arm's size, rounded down to 1, 2 or 5 times a power of ten (1 if it shows as is)."""
    largest = max((float(np.max(np.abs(columns[f"{b}.flex.displacement"])))
                   for b in beams_of(columns)), default=0.0)
    size = sum(lengths.values())
    if largest <= 0 or largest >= VISIBLE * size:
        return 1.0
    k = VISIBLE * size / largest
    decade = 10 ** math.floor(math.log10(k))
    return float(max(m for m in (1, 2, 5) if m * decade <= k) * decade)


def beam_shape(columns, beam, length, k, magnify):
    """(x, y) of ``beam`` at sample ``k``: its chord from the tip back by its length at
    the chord angle, and the cubic on its end tangents, its deflection ``magnify``
    times."""
    tip = np.array([columns[f"{beam}.tip.x"][k], columns[f"{beam}.tip.y"][k]])
    chord = float(columns[f"{beam}.chord_angle"][k])
    d = float(columns[f"{beam}.flex.displacement"][k])
    slope = float(columns[f"{beam}.flex.slope"][k])
    a0 = -math.asin(max(-1.0, min(1.0, d / length)))  # root tangent from the chord
    a1 = a0 + slope                                    # tip tangent from the chord
    xi = np.linspace(0.0, 1.0, SHAPE_POINTS)
    w = magnify * length * (a0 * (xi - 2 * xi**2 + xi**3) + a1 * (xi**3 - xi**2))
    along, across = np.array([math.cos(chord), math.sin(chord)]), \
        np.array([-math.sin(chord), math.cos(chord)])
    start = tip - length * along
    points = start + np.outer(xi * length, along) + np.outer(w, across)
    return points[:, 0], points[:, 1]


def energy_residual(columns):
    """E - E0 - W_in + W_diss, the energy balance's residual (zero for exact
    integration), or None without the energy outputs."""
    need = ("energy.total", "energy.input_work", "energy.dissipated")
    if not all(n in columns for n in need):
        return None
    total = columns["energy.total"]
    return total - total[0] - columns["energy.input_work"] + columns["energy.dissipated"]


def plot_run(path, title, time, columns, lengths, inputs=None, magnify=None):
    """The picture of a run: the arm at six instants over its tip paths (deflections
    ``magnify`` times, default :func:`default_magnify`), the ``inputs`` ({name: array},
    default those among ``columns``), each beam's flexural displacement on its own axes
    and the energy balance's residual. ``lengths`` {beam: length [m]}."""
    plt = _pyplot()
    beams = beams_of(columns)
    magnify = default_magnify(columns, lengths) if magnify is None else magnify
    inputs = inputs or {}
    fig = plt.figure(figsize=(15, 7.5))
    grid = fig.add_gridspec(max(2, len(beams)), 3, width_ratios=(1.25, 1, 1))
    ax_arm = fig.add_subplot(grid[:, 0])
    half = grid.nrows // 2
    ax_energy = fig.add_subplot(grid[half:, 1] if inputs else grid[:, 1])
    instants = np.linspace(0, len(time) - 1, 6).round().astype(int)
    shades = plt.cm.viridis(np.linspace(0.0, 0.85, len(instants)))
    for beam in beams:
        ax_arm.plot(columns[f"{beam}.tip.x"], columns[f"{beam}.tip.y"], lw=0.8, color="0.6")
    for k, shade in zip(instants, shades):
        for n, beam in enumerate(beams):
            x, y = beam_shape(columns, beam, lengths[beam], k, magnify)
            ax_arm.plot(x, y, color=shade, lw=2.2, label=f"t = {time[k]:.3g} s" if n == 0 else None)
            ax_arm.plot(x[-1], y[-1], "o", color=shade, ms=3)
    ax_arm.set(xlabel="X [m]", ylabel="Y [m]",
               title=f"{title}: the arm at six instants over its tip paths (grey)\n"
                     f"flexural deflection drawn x{magnify:g}")
    ax_arm.set_aspect("equal", adjustable="datalim")
    ax_arm.legend(fontsize=8, loc="best")
    if inputs:  # else the energy balance takes their place
        ax_in = fig.add_subplot(grid[:half, 1])
        for name, values in inputs.items():
            ax_in.plot(time, values, label=name)
        ax_in.legend(fontsize=8)
        ax_in.set(title="inputs", xlabel="time [s]")
    residual = energy_residual(columns)
    if residual is not None:
        e0 = columns["energy.total"][0]
        ax_energy.plot(time, residual, color="tab:red")
        ax_energy.set(title="energy balance: E - E0 - W_in + W_diss",
                      ylabel=f"residual [J] (E0 = {e0:.4g} J)")
    ax_energy.set(xlabel="time [s]")
    for n, beam in enumerate(beams):
        ax = fig.add_subplot(grid[n, 2])
        ax.plot(time, 1e3 * columns[f"{beam}.flex.displacement"], lw=0.9)
        ax.set(ylabel=f"{beam} [mm]")
        if n == 0:
            ax.set_title("flexural tip displacements")
        if n == len(beams) - 1:
            ax.set_xlabel("time [s]")
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)


def animate_run(path, title, time, columns, lengths, magnify=None, frames=120, fps=24):
    """An animation of the arm over the run (at most ``frames`` frames, its tips trailing
    their paths), deflections ``magnify`` times (default :func:`default_magnify`): a .gif
    (pillow) or, where ffmpeg is installed, an .mp4."""
    plt = _pyplot()
    from matplotlib import animation

    from .console import animation_problem
    problem = animation_problem(path)
    if problem:
        raise ValueError(problem)
    suffix = str(path).rsplit(".", 1)[-1].lower()
    beams = beams_of(columns)
    magnify = default_magnify(columns, lengths) if magnify is None else magnify
    samples = np.unique(np.linspace(0, len(time) - 1, min(frames, len(time))).round().astype(int))
    shapes = [[beam_shape(columns, b, lengths[b], k, magnify) for b in beams] for k in samples]
    xs = np.concatenate([x for frame in shapes for x, _ in frame])
    ys = np.concatenate([y for frame in shapes for _, y in frame])
    width, height = max(np.ptp(xs), 1e-9), max(np.ptp(ys), 1e-9)
    fig, ax = plt.subplots(figsize=(min(8.0, max(3.5, 5.0 * width / height)), 5))
    pad = 0.05 * max(width, height)
    ax.set(xlim=(xs.min() - pad, xs.max() + pad), ylim=(ys.min() - pad, ys.max() + pad),
           xlabel="X [m]", ylabel="Y [m]")
    ax.set_aspect("equal")
    ax.set_title(f"{title}: flexural deflection x{magnify:g}", fontsize=10)
    lines = [ax.plot([], [], lw=2.5, color=f"C{n}")[0] for n in range(len(beams))]
    trails = [ax.plot([], [], lw=0.8, color=f"C{n}", alpha=0.6)[0] for n in range(len(beams))]
    clock = ax.text(0.02, 0.97, "", transform=ax.transAxes, fontsize=9, va="top",
                    bbox=dict(facecolor="white", edgecolor="none", alpha=0.8))

    def draw(f):
        k = samples[f]
        for n, (beam, line, trail) in enumerate(zip(beams, lines, trails)):
            line.set_data(*shapes[f][n])
            trail.set_data(columns[f"{beam}.tip.x"][:k + 1], columns[f"{beam}.tip.y"][:k + 1])
        clock.set_text(f"t = {time[k]:.2f} s")
        return [*lines, *trails, clock]

    movie = animation.FuncAnimation(fig, draw, frames=len(samples), blit=True)
    writer = animation.PillowWriter(fps=fps) if suffix == "gif" else \
        animation.FFMpegWriter(fps=fps)
    movie.save(str(path), writer=writer, dpi=80)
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
        ax.set_title(f"{m.frequency_hz:.4g} Hz, zeta {shown_damping(m, lm):.2g}\n"
                     f"{m.node} moves most",
                     fontsize=9)
        ax.set_aspect("equal", adjustable="datalim")
        ax.axis("off")
    fig.suptitle(f"{model.scene.name}: mode shapes at {where or f't = {lm.time:g} s'} "
                 f"(grey: the operating point)")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def animate_mode(path, model, lm, number, where=None, frames=40, fps=20):
    """An animation (.gif) of mode ``number`` (1-based, as ``flexbeam linearize --modes``
    lists them): the arm at the operating point displaced along the mode's shape over one
    period, the largest displacement 15 % of the arm's size."""
    plt = _pyplot()
    from matplotlib import animation
    modes = lm.modes()
    if not 1 <= number <= len(modes):
        raise LinearizeError(f"--animate-mode {number}: the linear model has modes 1 to "
                             f"{len(modes)}")
    m = modes[number - 1]
    if m.frequency_hz == 0 or m.eigenvalue.imag == 0:
        raise LinearizeError(f"--animate-mode {number}: mode {number} does not oscillate (a "
                             f"rigid-body mode or a real eigenvalue); give a flexible one "
                             f"(--modes N lists them)")
    nf = model.arrays.n_free
    x = lm.nodes
    size = float(np.ptp(x, axis=0).max()) or 1.0
    s = m.shape.reshape(-1, 2)
    s = 0.15 * size * s / max(np.abs(s).max(), 1e-300)
    fig, ax = plt.subplots(figsize=(5, 4.5))
    phases = np.exp(2j * np.pi * np.arange(frames) / frames)
    shapes = []
    for phase in phases:
        moved = x.copy()
        moved[:nf] += (s * phase).real
        shapes.append(moved)
    every = np.concatenate(shapes)
    pad = 0.05 * size
    ax.set(xlim=(every[:, 0].min() - pad, every[:, 0].max() + pad),
           ylim=(every[:, 1].min() - pad, every[:, 1].max() + pad))
    ax.set_aspect("equal")
    ax.axis("off")
    ax.set_title(f"{model.scene.name}: mode {number}, {m.frequency_hz:.4g} Hz, zeta "
                 f"{shown_damping(m, lm):.2g}\nat {where or f't = {lm.time:g} s'} "
                 f"(grey), displacement not to scale", fontsize=9)
    for nodes in model.topology.beam_nodes:
        ax.plot(x[nodes, 0], x[nodes, 1], color="0.75", lw=2)
    lines = [ax.plot([], [], "o-", ms=2.5, lw=1.8, color=f"C{n}")[0]
             for n in range(len(model.topology.beam_nodes))]

    def draw(f):
        for line, nodes in zip(lines, model.topology.beam_nodes):
            line.set_data(shapes[f][nodes, 0], shapes[f][nodes, 1])
        return lines

    movie = animation.FuncAnimation(fig, draw, frames=frames, blit=True)
    movie.save(str(path), writer=animation.PillowWriter(fps=fps), dpi=80)
    plt.close(fig)


def shown_damping(mode, lm):
    """A mode's damping ratio as printed: 0 where its eigenvalue's real part is below
    the round-off of the eigenvalue solver, eps ||A||_1 (an undamped mode's computes as
    +-1e-15, not a damping)."""
    noise = np.finfo(float).eps * np.linalg.norm(lm.A, 1)
    return 0.0 if abs(mode.eigenvalue.real) <= noise else mode.damping_ratio


def bode_phase(h):
    """The phase [deg] of a frequency response ``h`` (low to high frequencies),
    unwrapped, its start in (-270, 90]: a response that lags starts in (-180, 0], one of
    negative gain at about -180 (never +180), a lead (a derivative) up to +90."""
    phase = np.degrees(np.unwrap(np.angle(h)))
    return phase - 360.0 * math.ceil((phase[0] - 90.0) / 360.0)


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
        ax_p.semilogx(frequencies, bode_phase(h))
    ax_m.set(ylabel="magnitude [dB]", title=title or "frequency response")
    ax_m.grid(True, which="both", alpha=0.3)
    ax_m.legend()
    ax_p.set(xlabel="frequency [Hz]", ylabel="phase [deg]")
    ax_p.grid(True, which="both", alpha=0.3)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


