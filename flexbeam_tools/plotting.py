"""Plots of a run: tip paths, flexural tip displacements, energies. Works on plain
columns (name -> array), so it serves the command line and FMU results alike."""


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
