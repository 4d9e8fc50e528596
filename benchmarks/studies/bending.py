"""The bending measures at small and large deflection: mesh convergence against an
independent reference, the elastica, the chord-frame validity bound, and the cost.

- reference: Exudyn's ANCF cable elements (benchmarks/studies/exudyn_two_link.py, trapezoidal
  rule) at 64 elements per beam for three cases of two_link: as shipped over 0.1 s
  (small deflection), and made soft (EI = 5 or 20 N m^2, EA = 2500 EI) and released
  from horizontal over 1 s (flexural tip displacement 0.31 and 0.12 m). Cached under
  results/bending/ (gitignored); its own convergence is printed: against 128 elements
  and against twice the time steps;
- convergence: beam2's tip path (largest distance over the run) and its flexural tip
  displacement against the reference, every bending measure at 8/16/32/64 elements per
  beam (dopri5, rtol 1e-9), with the observed orders;
- elastica: the static tip deflection and rotation of a clamped cantilever under its
  weight (q L^3 / EI) and under a tip force (P L^2 / EI), and the flexural tip
  displacement (the tip's distance from the clamp's tangent), relative errors against
  the boundary-value solution with the cantilever's own axial compliance
  (tests/support/elastica.py), at 8/16/32/64 elements, with the orders;
- bound: five_point at 32 elements on the heavy and tip-loaded cantilever: its tip
  error against the chord-frame deflection (largest |Y| / L), where it passes 1 %
  (model.run.simulation.CHORD_DEFLECTION_BOUND);
- cost: CPU time per evaluation inside the compiled RK4 segment, two_link at 8 and 32
  elements per beam, every measure relative to five_point (interleaved rounds, the
  best of each);
- compile: the first run of two_link in a fresh process with an empty numba cache, per
  measure (the CPU and wall time of compiling its kernels), relative to five_point;
- self: the model's own successive differences (beam2's tip path and flexural
  displacement, 16 to 128 elements) on the soft EI = 5 case, as shipped (EA = 2500 EI)
  and with EA ten times higher: whether an order below the elastica's is the model's
  or the reference's, and how much of it the axial bars carry;
- arm: the torque-driven arm of tests/support/torque_arm.py (two soft links, a geared shoulder
  rotor, friction at both joints, an offset payload, smooth joint torques), 0.35 s
  (past the peak of link 1's bending at 0.28 s), every measure at 8/16/32/64 elements
  against corotational at 64 (whose own 32-to-64 difference is printed): link 1's
  flexural displacement (relative to its peak), the shoulder angle, the elastic energy
  (relative to its peak), and what the validity monitor saw and said;
- rule: the validity monitor's rule for the chord-frame measures (five_point, paper)
  against their flexural errors (the worst of every beam's flex.displacement and
  flex.slope, relative to its peak): the arm at four torque amplitudes, the two soft
  two_link cases, the spin-up beam at Omega = 4 and 6 rad/s (10 s) against corotational
  at 64 elements, and the static cantilevers against the elastica; each row gives the
  largest end-tangent angle to the chord and chord deflection the monitor recorded,
  the error, and whether the run warned. The last line: the largest error of a silent
  run (the rule holds if it is below 1 %).

    python benchmarks/studies/bending.py [--parts reference,convergence,elastica,bound,cost,
                                          compile,self,arm,rule] [--elements 8,16,32,64]
                                         [--measures ...] [--results]
"""
import argparse
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "lib"))  # _setup does the rest
import _setup  # noqa: E402,F401,I001  (the environment: before numpy loads BLAS)
from _results import named, recorded, results_option  # noqa: E402
import numpy as np

import model
from _models import limit, load
from _setup import CLOCK, ROOT

from support import torque_arm  # noqa: E402
from support.elastica import EA, EI, L, cantilever, elastica, static_tip  # noqa: E402
from model.scene.profiles import spin_up_signals  # noqa: E402
from model.run.segment import CHORD_DEFLECTION_BOUND, END_ANGLE_BOUND  # noqa: E402

SCENE = ROOT / "scenes" / "two_link.toml"
CACHE = ROOT / "results" / "bending"
MEASURES = ("paper", "five_point", "exact", "corotational")
ALL_PARTS = ("reference", "convergence", "elastica", "bound", "cost", "compile", "self",
             "arm", "rule")
DEFAULT_PARTS = "convergence,elastica,bound,cost"


def soft(EI):
    """two_link made soft (EA = 2500 EI) and released from horizontal."""
    return {"beam1.EI": EI, "beam2.EI": EI, "beam1.EA": 2500 * EI, "beam2.EA": 2500 * EI,
            "joint1.angle0": np.pi / 2, "joint2.angle0": 0.0}


#: name -> (description, duration [s], overrides of two_link, Exudyn's time steps at 64
#: elements and its Newton tolerance). The error of the trapezoidal rule falls at second
#: order; these steps keep it below 1e-6 m on the tip. Stiff as shipped (EA = 2.5e6 N),
#: the residual stalls near 1e-8 of its scale, above Exudyn's default tolerance: its
#: Newton iteration then fails and the step is cut down to 4e-7 s (165 s of CPU for
#: 0.1 s, off the 1e-3 s sampling grid); at 1e-5 it converges in about two iterations
#: a step at 64 and at 128 elements (1e-6: at 64 only).
CASES = {
    "small": ("two_link as shipped (small deflection), 0.1 s", 0.1, {}, 8000, 1e-5),
    "soft5": ("two_link, EI = 5, released from horizontal, 1 s", 1.0, soft(5.0), 64000, None),
    "soft20": ("two_link, EI = 20, released from horizontal, 1 s", 1.0, soft(20.0), 64000,
               None),
}


def exudyn_path(case, elements, steps, newton_rtol):
    """Exudyn's beam2 tip path and flexural displacement for a case, cached."""
    _, t_end, overrides, _, _ = CASES[case]
    path = CACHE / f"exudyn_{case}_{elements}_{steps}_{newton_rtol}.npz"
    if not path.exists():
        import exudyn_two_link as ex
        scene = model.load_scene(SCENE, overrides=overrides)
        beam = scene.beams["beam1"]
        joints = scene.joints
        # absolute angles from the downward vertical of the two beams
        a1 = joints["joint1"].angle0
        angles = (a1, a1 + joints["joint2"].angle0)
        t0 = CLOCK()
        t, tip, flex = ex.beam2_path(elements, steps, t_end, beam.EI, beam.EA, angles,
                                     newton_rtol=newton_rtol)
        if not np.allclose(t, np.arange(len(t)) * 1e-3, atol=1e-9):
            raise RuntimeError(f"Exudyn ({case}, {elements} el, {steps} steps) cut its steps: "
                               f"its samples are off the 1e-3 s grid")
        CACHE.mkdir(parents=True, exist_ok=True)
        np.savez(path, t=t, tip=tip, flex=flex, cpu=CLOCK() - t0)
    data = np.load(path)
    return data["t"], data["tip"], data["flex"]


def reference(case):
    """The reference (Exudyn at 64 elements), after printing how far it is from 128
    elements, from twice the time steps and from a tighter Newton tolerance."""
    steps, rtol = CASES[case][3:]
    t, tip, flex = exudyn_path(case, 64, steps, rtol)
    checks = [("128 elements", 128, steps, rtol), ("2x time steps", 64, 2 * steps, rtol)]
    if rtol is not None:
        checks.append(("a 10x tighter Newton tolerance", 64, steps, rtol / 10))
    for label, el, n, tol in checks:
        _, tip2, flex2 = exudyn_path(case, el, n, tol)
        print(f"  {case}: Exudyn 64 el, {steps} steps against {label}: tip "
              f"{np.max(np.linalg.norm(tip - tip2, axis=1)):.1e} m, flex.displacement "
              f"{np.max(np.abs(flex - flex2)):.1e} m", flush=True)
    return t, tip, flex


def run(case, bending, elements, **extra):
    """(times, beam2 tip path, beam2 flexural displacement, evaluations) of the model,
    with ``extra`` overrides on top of the case's."""
    _, t_end, overrides, _, _ = CASES[case]
    overrides = {**overrides, **extra}
    m = model.assemble(model.load_scene(SCENE, overrides={
        "beam1.elements": elements, "beam2.elements": elements, "bending": bending,
        **overrides}))
    t, rows, sim = model.simulate(m, t_end, method="dopri5", interval=1e-3, rtol=1e-9,
                                  atol=1e-12)
    o = sim.output_index
    return (t, rows[:, [o["beam2.tip.x"], o["beam2.tip.y"]]],
            rows[:, o["beam2.flex.displacement"]], sim.evaluations)


def order(previous, error):
    return f"{np.log2(previous / error):5.2f}" if previous else "     "


def convergence(cases, measures, meshes):
    for case in cases:
        t_ref, tip_ref, flex_ref = reference(case)
        print(f"\n{CASES[case][0]}: largest flexural tip displacement "
              f"{np.max(np.abs(flex_ref)):.4f} m; errors against Exudyn at 64 elements")
        print(f"{'bending':12s} {'el':>3s} | {'tip error':>9s} {'order':>5s} | "
              f"{'flex error':>10s} {'order':>5s} | evaluations")
        for b in measures:
            last = {}
            for n in meshes:
                t, tip, flex, evals = run(case, b, n)
                assert np.allclose(t, t_ref, atol=1e-9), "the samples differ from the reference's"
                tip_err = np.max(np.linalg.norm(tip - tip_ref, axis=1))
                flex_err = np.max(np.abs(flex - flex_ref))
                print(f"{b:12s} {n:3d} | {tip_err:9.2e} {order(last.get('tip'), tip_err)} | "
                      f"{flex_err:10.2e} {order(last.get('flex'), flex_err)} | {evals}",
                      flush=True)
                last = {"tip": tip_err, "flex": flex_err}


def elastica_table(measures, meshes):
    compliance = EI / (EA * L * L)
    print("\nelastica (axial compliance EI / (EA L^2) = "
          f"{compliance:g}): relative errors of tip deflection, tip rotation and "
          "flexural tip displacement")
    for kind in ("heavy", "tip"):
        for alpha in (1.0, 3.0, 10.0):
            d_ref, r_ref = elastica(alpha, kind, compliance)
            print(f"{kind} load, alpha = {alpha:g}: deflection/L {d_ref:.5f}, rotation "
                  f"{r_ref:.5f} rad")
            for b in measures:
                cells, last = [], {}
                for n in meshes:
                    d, r, _ = static_tip(cantilever(n, alpha, kind, b),
                                         tip_force=alpha if kind == "tip" else 0.0)
                    errs = {"d": abs(d / d_ref - 1), "r": abs(r / r_ref - 1),
                            "f": abs(-static_tip.flex / d_ref - 1)}
                    cells.append(f"{n:2d}: {errs['d']:.1e} {order(last.get('d'), errs['d'])} "
                                 f"{errs['r']:.1e} {errs['f']:.1e}")
                    last = errs
                print(f"  {b:12s} " + " | ".join(cells), flush=True)


def bound_table():
    print("\nfive_point at 32 elements: tip deflection error against the chord-frame "
          "deflection and the largest angle of an end tangent to the chord")
    print(f"{'load':5s} {'alpha':>5s} {'chord defl/L':>12s} {'end angle':>9s} {'tip err':>8s}")
    for kind in ("heavy", "tip"):
        for alpha in (0.5, 1.0, 2.0, 2.5, 2.75, 3.0, 4.0) if kind == "heavy" else \
                (0.5, 1.0, 1.5, 1.75, 2.0, 3.0):
            d, _, _ = static_tip(cantilever(32, alpha, kind, "five_point"),
                                 tip_force=alpha if kind == "tip" else 0.0)
            err = d / elastica(alpha, kind)[0] - 1
            print(f"{kind:5s} {alpha:5g} {static_tip.chord:12.4f} {static_tip.end_angle:9.4f} "
                  f"{err:+8.4f}", flush=True)


def cost_table(measures, rounds=15, evaluations=20000):
    """CPU time per evaluation in the compiled RK4 segment (two_link from rest), the
    best of interleaved rounds, relative to five_point."""
    sims = {}
    for el in (8, 32):
        for b in measures:
            m = load(el, "default", bending=b)
            dt = 0.5 * limit(m)
            sim = model.Simulation(m, "rk4", dt)
            sim.advance(10 * dt)  # compiled (or loaded from the cache) before any timing
            sims[(el, b)] = (sim, dt)
    best = {}
    for _ in range(rounds):
        for key, (sim, dt) in sims.items():
            sim.reset()
            start, t0 = sim.evaluations, time.thread_time()
            sim.advance(evaluations / 4 * dt)
            us = (time.thread_time() - t0) / (sim.evaluations - start) * 1e6
            best[key] = min(best.get(key, np.inf), us)
    print("\ncost per evaluation in the RK4 segment (us, best of "
          f"{rounds} interleaved rounds), relative to five_point")
    for el in (8, 32):
        base = best[(el, "five_point")]
        print(f"  {el:2d} el/beam: " + "  ".join(
            f"{b} {best[(el, b)]:.2f} ({best[(el, b)] / base:.2f})" for b in measures))


def compile_table(measures, rounds=2):
    """The first run of two_link (import, model, Simulation, 1 ms of RK4) in a fresh
    process with an empty numba cache, per measure in interleaved rounds: CPU and wall
    time of compiling its kernels, the best of the rounds, relative to five_point."""
    import os
    import shutil
    import tempfile
    from pathlib import Path

    from perf_compile import COMPILE_PROBE, _probe
    env0 = {k: v for k, v in os.environ.items() if k not in ("NUMBA_CACHE_DIR",)}
    best = {}
    with tempfile.TemporaryDirectory() as tmp:
        for r in range(rounds):
            for b in measures:
                scene = Path(tmp) / f"two_link_{b}.toml"
                scene.write_text(SCENE.read_text().replace(
                    'gravity = 9.81', f'gravity = 9.81\nbending = "{b}"', 1))
                cache = Path(tmp) / f"cache_{b}_{r}"
                run = _probe(COMPILE_PROBE, [str(scene)], dict(env0, NUMBA_CACHE_DIR=str(cache)))
                shutil.rmtree(cache, ignore_errors=True)
                old = best.get(b, {"cpu": np.inf, "first": np.inf})
                best[b] = {k: min(old[k], run[k]) for k in ("cpu", "first")}
    base = best["five_point"]
    print(f"\nfirst run with an empty numba cache (two_link, RK4; best of {rounds} interleaved "
          f"rounds), relative to five_point")
    for b in measures:
        print(f"  {b:12s} CPU {best[b]['cpu']:6.2f} s ({best[b]['cpu'] / base['cpu']:.2f})  "
              f"wall {best[b]['first']:6.2f} s ({best[b]['first'] / base['first']:.2f})")


def self_convergence(measures, meshes=(16, 32, 64, 128)):
    print("\nsuccessive differences on two_link, EI = 5, released from horizontal, 1 s "
          "(tip path, flexural displacement; largest over the run)")
    for b in measures:
        for factor in (2500, 25000):
            ea = {"beam1.EA": factor * 5.0, "beam2.EA": factor * 5.0}
            paths = {n: run("soft5", b, n, **ea) for n in meshes}
            last = {}
            for a, c in zip(meshes[:-1], meshes[1:]):
                tip = np.max(np.linalg.norm(paths[a][1] - paths[c][1], axis=1))
                flex = np.max(np.abs(paths[a][2] - paths[c][2]))
                print(f"  {b:12s} EA = {factor} EI, {a:3d} to {c:3d} el: tip {tip:.2e} m "
                      f"{order(last.get('tip'), tip)}, flex {flex:.2e} m "
                      f"{order(last.get('flex'), flex)}", flush=True)
                last = {"tip": tip, "flex": flex}


ARM_TIME = 0.35  # s: past the peak of link 1's bending (0.28 s)


def flexural(sim, rows):
    """{output: column} of every beam's flexural outputs."""
    return {n: rows[:, i] for n, i in sim.output_index.items()
            if n.endswith((".flex.displacement", ".flex.slope"))}


def flexural_error(run, ref):
    """The worst error of the flexural outputs of ``run`` against ``ref`` (both (times,
    outputs, simulation)), each relative to its peak in ``ref``."""
    mine, theirs = flexural(run[2], run[1]), flexural(ref[2], ref[1])
    return max(np.max(np.abs(mine[n] - theirs[n])) / np.max(np.abs(theirs[n])) for n in theirs)


def arm_run(bending, elements, scale=1.0):
    return torque_arm.run(torque_arm.arm(elements, bending), ARM_TIME,
                          shoulder=scale * torque_arm.SHOULDER, elbow=scale * torque_arm.ELBOW)


def arm_table(measures, meshes):
    ref = arm_run("corotational", 64)
    o = ref[2].output_index
    names = ("beam1.flex.displacement", "shoulder.angle", "energy.elastic")
    peak = {n: np.max(np.abs(ref[1][:, o[n]])) for n in names}

    def errors(run):
        e = {n: np.max(np.abs(run[1][:, o[n]] - ref[1][:, o[n]])) for n in names}
        return e[names[0]] / peak[names[0]], e[names[1]], e[names[2]] / peak[names[2]]

    print(f"\ntorque-driven arm (tests/support/torque_arm.py), {ARM_TIME} s: link 1's flexural "
          f"displacement peaks at {peak[names[0]]:.4f} m, the elastic energy at "
          f"{peak[names[2]]:.3f} J; errors against corotational at 64 elements")
    print(f"{'bending':12s} {'el':>3s} | {'flex1/peak':>10s} {'shoulder rad':>12s} "
          f"{'elastic/peak':>12s} | {'end angle':>9s} {'chord/L':>7s} warned | evaluations")
    for b in measures:
        for n in meshes:
            run = ref if (b, n) == ("corotational", 64) else arm_run(b, n)
            f, a, e = errors(run)
            sim = run[2]
            print(f"{b:12s} {n:3d} | {f:10.2e} {a:12.2e} {e:12.2e} | {sim.max_end_angle:9.4f} "
                  f"{sim.max_chord_deflection:7.4f} {'yes' if sim.warnings else 'no':6s} | "
                  f"{sim.evaluations}", flush=True)


def rule_row(case, b, n, error, sim_or_values):
    angle, chord, warned = sim_or_values
    print(f"{case:22s} {b:10s} {n:3d} | {angle:9.4f} {chord:7.4f} {warned:6s} | {error:9.2e}",
          flush=True)
    return error if warned == "no" else 0.0


def monitor(sim):
    return sim.max_end_angle, sim.max_chord_deflection, "yes" if sim.warnings else "no"


def dynamic_cases():
    """name -> run(bending, elements) -> (times, outputs, simulation)."""
    def two_link(EI):
        def run(b, n):
            m = model.assemble(model.load_scene(SCENE, overrides={
                **soft(EI), "beam1.elements": n, "beam2.elements": n, "bending": b}))
            t, rows, sim = model.simulate(m, 1.0, method="dopri5", rtol=1e-9, atol=1e-12)
            return t, rows, sim
        return run

    def spin(omega):
        def run(b, n):
            m = model.assemble(model.load_scene(ROOT / "scenes" / "spin_up.toml", overrides={
                "beam1.elements": n, "bending": b}))
            return model.simulate(m, 10.0, method="dopri5", rtol=1e-8, atol=1e-11,
                                  signals=spin_up_signals(10.0, omega))
        return run

    cases = {f"arm x {k:g}": (lambda b, n, k=k: arm_run(b, n, k)) for k in (0.2, 0.25, 0.5, 1.0)}
    cases.update({"two_link EI = 5": two_link(5.0), "two_link EI = 20": two_link(20.0),
                  "spin-up Omega = 4": spin(4.0), "spin-up Omega = 6": spin(6.0)})
    return cases


def rule_table(measures, meshes):
    measures = [b for b in measures if b in ("paper", "five_point")]
    print(f"\nthe validity rule of the chord-frame measures: warn above an end-tangent angle "
          f"of {END_ANGLE_BOUND:g} rad or a chord deflection of {CHORD_DEFLECTION_BOUND:g} L; "
          f"the worst flexural error relative to its peak (at coarse meshes it includes the "
          f"measure's discretisation error, which refining removes)")
    print(f"{'case':22s} {'bending':10s} {'el':>3s} | {'end angle':>9s} {'chord/L':>7s} "
          f"warned | {'flex error':>9s}")
    silent = dict.fromkeys(measures, 0.0)
    for case, run in dynamic_cases().items():
        ref = run("corotational", 64)
        for b in measures:
            for n in meshes:
                r = run(b, n)
                silent[b] = max(silent[b], rule_row(case, b, n, flexural_error(r, ref),
                                                    monitor(r[2])))
    for kind, alphas in (("heavy", (0.5, 1.0, 2.0, 3.0)), ("tip", (0.5, 1.0, 1.5, 2.0))):
        for alpha in alphas:
            d_ref = elastica(alpha, kind, EI / (EA * L * L))[0]
            for b in measures:
                for n in meshes:
                    static_tip(cantilever(n, alpha, kind, b),
                               tip_force=alpha if kind == "tip" else 0.0)
                    angle, chord = static_tip.end_angle, static_tip.chord
                    warned = "yes" if (angle > END_ANGLE_BOUND or
                                       chord > CHORD_DEFLECTION_BOUND) else "no"
                    error = abs(-static_tip.flex / d_ref - 1)
                    silent[b] = max(silent[b], rule_row(f"elastica {kind} {alpha:g}", b, n,
                                                        error, (angle, chord, warned)))
    for b, error in silent.items():
        print(f"{b}: largest flexural error of a run that did not warn {error:.2e}")


def main():
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--parts", default=DEFAULT_PARTS)
    parser.add_argument("--cases", default=",".join(CASES))
    parser.add_argument("--measures", default=",".join(MEASURES))
    parser.add_argument("--elements", default="8,16,32,64")
    results_option(parser, "bending")
    a = parser.parse_args()
    parts, measures = a.parts.split(","), a.measures.split(",")
    with recorded(a.results, "bending" if a.parts == DEFAULT_PARTS else
                  named("bending", parts, ALL_PARTS)):
        meshes = [int(n) for n in a.elements.split(",")]
        cases = a.cases.split(",")
        if "reference" in parts:
            for case in cases:
                reference(case)
        if "convergence" in parts:
            convergence(cases, measures, meshes)
        if "elastica" in parts:
            elastica_table(measures, meshes)
        if "bound" in parts:
            bound_table()
        if "cost" in parts:
            cost_table(measures)
        if "compile" in parts:
            compile_table(measures)
        if "self" in parts:
            self_convergence(measures)
        if "arm" in parts:
            arm_table(measures, meshes)
        if "rule" in parts:
            rule_table(measures, meshes)


if __name__ == "__main__":
    main()
