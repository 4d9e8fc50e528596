"""Per-doStep overhead of the FMU: fmpy.simulate_fmu vs a direct model.simulate of
two_link, 0..2 s, communication step 1e-3 s (2000 steps), best of 5 each.

    python tests/fmu_benchmark.py
(not a test: tests assert work counts, never wall times)"""
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
import fmpy  # noqa: E402

import model  # noqa: E402
from fmu_helpers import SCENES, Slave, fmu_path, output_names  # noqa: E402


def best(f, n=5):
    times = []
    for _ in range(n):
        t = time.perf_counter()
        f()
        times.append(time.perf_counter() - t)
    return min(times)


def main():
    path = str(fmu_path("two_link"))
    m = model.assemble(model.load_scene(SCENES / "two_link.toml"))
    fmpy.simulate_fmu(path, output_interval=1e-3)  # warm up
    t_fmu = best(lambda: fmpy.simulate_fmu(path, output_interval=1e-3))
    t_direct = best(lambda: model.simulate(m, 2.0, interval=1e-3))

    s = Slave(path, "bench", logging=False).init()
    names = output_names(s.md)
    vrs = [s.vr[n] for n in names]

    def bare():  # the FMU calls alone: one doStep and one getReal of all outputs per step
        s.fmu.reset()
        s.init()
        for k in range(2000):
            s.fmu.doStep(k * 1e-3, 1e-3)
            s.fmu.getReal(vrs)
    t_bare = best(bare)
    s.free()
    print(f"simulate_fmu {t_fmu * 1e3:.1f} ms, model.simulate {t_direct * 1e3:.1f} ms, "
          f"FMU calls only (doStep + getReal of {len(vrs)} outputs) {t_bare * 1e3:.1f} ms")
    print(f"per doStep: simulate_fmu - direct = {(t_fmu - t_direct) / 2000 * 1e6:.0f} us, "
          f"bare FMU loop - direct = {(t_bare - t_direct) / 2000 * 1e6:.0f} us "
          f"(direct: {t_direct / 2000 * 1e6:.1f} us per step)")


if __name__ == "__main__":
    main()
