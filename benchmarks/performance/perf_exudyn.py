"""Part ``exudyn``: an accuracy-matched comparison with Exudyn
(``benchmarks/studies/exudyn_two_link.py``) with free steps: a converged reference, the
cheapest settings of each code reaching a beam2 tip error of 1e-3, 1e-4, 1e-5 m (max
over 2 s), and the ratios of their CPU times, ours directly and through FMPy. Ours
always runs on the 1 ms output grid; Exudyn takes from 250 steps in 2 s. The part
``grid`` (perf_grid.py) holds Exudyn to the same grid; both use the searches and the
comparison here.
"""
import math
import time
from pathlib import Path

import _setup  # noqa: F401,I001  (the environment: before numpy loads BLAS)
import numpy as np  # noqa: E402

import model
from _models import DISCRETISATIONS, METHODS, TIP, limit, load, two_link_fmu, warm_up
from _setup import CLOCK

TOLERANCES = (1e-3, 1e-4, 1e-5)
#: Exudyn's step counts over 2 s (from 8 ms steps) and solvers (solver, rho_inf)
FREE_STEPS = (250, 500, 1000, 2000, 4000, 8000, 16000, 32000)
SOLVERS = (("trap2", None), ("ga", 0.9))
#: candidates of each code re-timed per tolerance (the cheapest of the search)
RETIMED = 2
_SEARCHES = {}  # (quick, finest tolerance) -> our runs, shared by the parts of a run


def tip_error(t, tip, ref):
    """max |tip - tip_ref| over the samples of t (times on the reference's 1e-3 grid)."""
    idx = np.rint((t - ref["t"][0]) / 1e-3).astype(int)
    ok = (idx >= 0) & (idx < len(ref["t"])) & np.isclose(ref["t"][np.clip(idx, 0, len(ref["t"]) - 1)], t, atol=1e-9)
    if np.count_nonzero(ok) < 0.9 * len(t) or len(t) < 2:
        raise ValueError("samples off the reference grid")
    return float(np.max(np.hypot(*(tip[ok] - ref["tip"][idx[ok]]).T)))


def reference(cache_dir, quick):
    """The converged reference: default discretisation, 64 el/beam, RK4 at half the
    stability limit; plus the runs that show it converged. Cached in cache_dir."""
    cache_dir = Path(cache_dir)
    cache_dir.mkdir(parents=True, exist_ok=True)
    runs = {}
    specs = [("ref", 64, 0.5), ("ref_dt2", 64, 0.25), ("el32", 32, 0.5), ("el16", 16, 0.5)]
    for key, el, frac in specs:
        path = cache_dir / f"reference_{el}_{frac}.npz"
        if not path.exists():
            m = load(el)
            dt = frac * limit(m)
            t0 = time.perf_counter()
            t, y, sim = model.simulate(m, 2.0, "rk4", dt, 1e-3)
            wall = time.perf_counter() - t0
            i = [sim.output_index[n] for n in TIP]
            np.savez(path, t=t, tip=y[:, i], dt=dt, wall=wall)
        runs[key] = dict(np.load(path))
    return runs


def exudyn_available():
    try:
        import exudyn  # noqa: F401
        return True
    except ImportError:
        return False


def ours_candidates(quick):
    """Settings of ours to try: dicts of discretisation, method, elements per beam and
    step: ``factor`` x the automatic step (explicit methods: 0.9 x the stability
    limit) or a fixed ``dt`` (implicit genalpha), plus solver options. Methods that
    this checkout does not have are skipped."""
    els = (2, 3, 4, 6, 8, 12, 16) if quick else (2, 3, 4, 5, 6, 8, 10, 12, 16, 24, 32)
    out = []
    for disc in DISCRETISATIONS:
        for el in els:
            out.append(dict(disc=disc, method="rk4", el=el, factor=1.0))
            for f in (1.0, 0.5, 0.25):
                out.append(dict(disc=disc, method="verlet", el=el, factor=f))
            if "dopri5" in METHODS:
                for rtol in (1e-6, 1e-8):
                    out.append(dict(disc=disc, method="dopri5", el=el, factor=0.0,
                                    options=dict(rtol=rtol, atol=rtol)))
            if "genalpha" in METHODS and disc == "default":
                for dt in (1e-3, 5e-4, 2.5e-4, 1.25e-4, 6.25e-5):
                    for rho in (0.9, 0.6):
                        out.append(dict(disc=disc, method="genalpha", el=el, dt=dt,
                                        options=dict(rho_inf=rho)))
    return out


def describe(c):
    opts = ", ".join(f"{k} {v:g}" for k, v in c.get("options", {}).items())
    return (f"{c['disc']}, {c['method']}, {c['el']} el, dt {c['dt_used']:.3g}"
            + (f", {opts}" if opts else ""))


def run_ours(c, t_end=2.0):
    """Run candidate c directly (assemble + simulate, 1e-3 s sampling): (t, tip, wall,
    dt, simulation)."""
    options = c.get("options", {})
    t0 = CLOCK()
    m = load(c["el"], c["disc"])
    if "dt" in c:
        dt = c["dt"]
    elif c["factor"] == 0.0:
        dt = 0.0
    else:
        sim = model.Simulation(m, c["method"], 0.0, **options)  # the automatic step
        dt = c["factor"] * sim.integrator.dt
    t, y, sim = model.simulate(m, t_end, c["method"], dt, 1e-3, **options)
    wall = CLOCK() - t0
    i = [sim.output_index[n] for n in TIP]
    return t, y[:, i], wall, dt, sim


def run_ours_fmu(fmu, c, t_end=2.0):
    """Run candidate c through FMPy (simulate_fmu, its settings as start values, 1e-3 s
    communication step): (t, tip, wall)."""
    import fmpy
    start = {"beam1.elements": c["el"], "beam2.elements": c["el"], "solver.method": c["method"],
             "solver.dt": c["dt_used"], **DISCRETISATIONS[c["disc"]],
             **{f"solver.{k}": v for k, v in c.get("options", {}).items()}}
    t0 = CLOCK()
    res = fmpy.simulate_fmu(str(fmu), stop_time=t_end, output_interval=1e-3, start_values=start,
                            validate=False)
    wall = CLOCK() - t0
    return res["time"], np.column_stack([res[n] for n in TIP]), wall


def exudyn_series(quick, steps=FREE_STEPS, solvers=SOLVERS):
    """Exudyn settings, in series of increasing steps per (solver, reduced, elements).
    Only reduced integration (``useReducedOrderIntegration=1``): in a survey it gave
    the same tip errors as full integration at 1.1-2x less cost."""
    els = (2, 4, 8, 16) if quick else (2, 3, 4, 6, 8, 12, 16, 24)
    for solver, rho in solvers:
        for reduced in (True,):
            for el in els:
                yield (solver, rho, reduced, el), steps


def reference_rows(table, part, refs):
    ref = refs["ref"]
    table.add(part, "reference: ours default, 64 el/beam, RK4 dt", float(ref["dt"]), "s",
              f"computed in {float(ref['wall']):.1f} s")
    d_dt = tip_error(refs["ref_dt2"]["t"], refs["ref_dt2"]["tip"], ref)
    d32 = tip_error(refs["el32"]["t"], refs["el32"]["tip"], ref)
    d16 = tip_error(refs["el16"]["t"], refs["el16"]["tip"], ref)
    rate = math.log2(d16 / d32) if d32 > 0 else float("nan")
    est = d32 / (2 ** rate - 1) if rate > 0 else float("nan")
    table.add(part, "reference: change with dt/2", d_dt, "m", "time-step error of the reference")
    table.add(part, "reference: 16 el and 32 el vs 64 el", f"{d16:.2g} / {d32:.2g}", "m",
              f"observed order {rate:.2f}; 64-el error estimate {est:.2g} m (Richardson)")


def work_counts(sim):
    """Internal steps, and for genalpha Newton iterations and Jacobian builds, of a run."""
    integ = sim.integrator
    counts = {"steps": sim.steps}
    for name in ("newton_iterations", "jacobian_builds"):
        if hasattr(integ, name):
            counts[name] = getattr(integ, name)
    return counts


def search_ours(ref, quick, finest):
    """Every candidate of ours run once (CPU time, tip error, work counts), each series
    until it reaches half the finest tolerance. Shared by the parts of one run."""
    for (q, f), runs in _SEARCHES.items():
        if q == quick and f <= finest:
            return runs
    warm_up()  # no JIT in the timings
    ours = []
    done = set()  # series (all but the mesh) that already reached the finest tolerance
    for c in ours_candidates(quick):
        series = (c["disc"], c["method"], c.get("factor"), c.get("dt"),
                  tuple(sorted(c.get("options", {}).items())))
        if series in done or (c["disc"] == "paper" and c["el"] > 8):
            continue  # the paper's chord measure converges elsewhere (docs/method.md §6)
        try:
            t, tip, wall, dt, sim = run_ours(c)
            err = tip_error(t, tip, ref)
        except Exception as exc:  # a divergence, a step the method refuses
            print(f"    ours {c}: {type(exc).__name__}: {str(exc)[:120]}", flush=True)
            continue
        ours.append(dict(c, dt_used=dt, wall=wall, err=err, **work_counts(sim)))
        if err < 0.5 * finest:
            done.add(series)
        print(f"    ours {describe(ours[-1])}: err {err:.3g} m, {wall:.3f} s", flush=True)
    _SEARCHES[(quick, finest)] = ours
    return ours


def search_exudyn(ref, quick, finest, steps=FREE_STEPS, solvers=SOLVERS):
    """Exudyn's runs: each series (solver, elements) over ``steps`` until its error
    reaches half the finest tolerance or a run costs more than the budget."""
    import exudyn_two_link as ex
    exu_runs = []
    floor = {}
    budget = 3.0 if quick else 10.0  # CPU s per run
    for (solver, rho, reduced, el), series_steps in exudyn_series(quick, steps, solvers):
        key = (solver, reduced)
        if floor.get(key, math.inf) < finest * 0.5:
            continue  # a coarser mesh of this series already reached the finest tolerance
        for n in series_steps:
            try:
                t, tip, wall, setup = ex.run(el, n, solver, rho if rho else 0.9, reduced)
                err = tip_error(t, tip, ref)
            except Exception as exc:  # Newton failure at a large step
                print(f"    exudyn {solver} {el} el {n} steps: {exc}", flush=True)
                continue
            exu_runs.append(dict(solver=solver, rho=rho, reduced=reduced, el=el, steps=n,
                                 wall=wall + setup, err=err))
            print(f"    exudyn {solver:5s} red={int(reduced)} {el:3d} el {n:6d} steps: "
                  f"err {err:.3g} m, {wall + setup:.3f} s", flush=True)
            # the error of the implicit steps falls unevenly (a plateau from 500 to 2000
            # steps, then second order): go on to the finest step unless the finest
            # tolerance is reached or a run costs more than the budget
            if err < finest * 0.5 or wall + setup > budget:
                break
        best_err = min((r["err"] for r in exu_runs if (r["solver"], r["reduced"]) == key
                        and r["el"] == el), default=math.inf)
        floor[key] = min(floor.get(key, math.inf), best_err)
    return exu_runs


def describe_exudyn(e):
    return (f"{e['solver']}{'' if e['rho'] is None else ' rho ' + str(e['rho'])}, "
            f"{'reduced' if e['reduced'] else 'full'} integration, {e['el']} el, "
            f"{e['steps']} steps")


def describe_work(r):
    """Internal steps per 1 ms, and Newton iterations and Jacobians per 1000 steps."""
    text = f"{r['steps'] / 2000:.3g} steps per ms"
    if "newton_iterations" in r:
        text += (f", per 1000 steps {1000 * r['newton_iterations'] / r['steps']:.0f} Newton "
                 f"iterations, {1000 * r['jacobian_builds'] / r['steps']:.3g} Jacobians")
    return text


def compare(table, part, tolerances, ours, exu_runs, fmu, repeats, ref, goals=(1.0, 1.0)):
    """Per tolerance: the RETIMED cheapest runs of each code in the searches, re-timed
    interleaved (best of ``repeats``), ours directly and through FMPy (each its own
    cheapest of our candidates; the FMPy run's tip error checked too); rows of the
    cheapest of each and of the ratios against ``goals`` (ours direct / Exudyn, ours
    through FMPy / Exudyn). Returns (tol, ours direct, ours FMPy, Exudyn, their CPU s)."""
    import exudyn_two_link as ex
    summary = []
    for tol in tolerances:
        ok_ours = [r for r in ours if r["err"] <= tol]
        ok_exu = [r for r in exu_runs if r["err"] <= tol]
        if not ok_ours:
            table.add(part, f"tol {tol:g}: ours", "not reached")
            continue
        cand_o = sorted(ok_ours, key=lambda r: r["wall"])[:RETIMED]
        cand_e = sorted(ok_exu, key=lambda r: r["wall"])[:RETIMED]
        t_co = [math.inf] * len(cand_o)
        t_cf = [math.inf] * len(cand_o)
        err_f = [None] * len(cand_o)
        t_ce = [math.inf] * len(cand_e)
        for _ in range(repeats):
            for k, c in enumerate(cand_o):
                t_co[k] = min(t_co[k], run_ours(c)[2])
                t, tip, wall = run_ours_fmu(fmu, c)
                t_cf[k], err_f[k] = min(t_cf[k], wall), tip_error(t, tip, ref)
            for k, c in enumerate(cand_e):
                t_ce[k] = min(t_ce[k], sum(ex.run(c["el"], c["steps"], c["solver"],
                                                  c["rho"] or 0.9, c["reduced"])[2:]))
        k, kf = int(np.argmin(t_co)), int(np.argmin(t_cf))
        o, t_o, of, t_f = cand_o[k], t_co[k], cand_o[kf], t_cf[kf]
        table.add(part, f"tol {tol:g}: ours cheapest", describe(o), "",
                  f"err {o['err']:.2g} m; {describe_work(o)}")
        table.add(part, f"tol {tol:g}: ours direct per simulated s", t_o / 2, "s")
        table.add(part, f"tol {tol:g}: ours via FMPy per simulated s", t_f / 2, "s",
                  f"{describe(of) if of is not o else 'the same settings'}; "
                  f"err through FMPy {err_f[kf]:.2g} m")
        if not cand_e:
            table.add(part, f"tol {tol:g}: Exudyn", "not reached" if exu_runs else "-")
            summary.append((tol, o, of, None, t_o, t_f, None))
            continue
        e, t_e = cand_e[int(np.argmin(t_ce))], min(t_ce)
        table.add(part, f"tol {tol:g}: Exudyn cheapest", describe_exudyn(e), "",
                  f"err {e['err']:.2g} m")
        table.add(part, f"tol {tol:g}: Exudyn per simulated s", t_e / 2, "s")
        for how, t_ours, goal in (("direct", t_o, goals[0]), ("FMPy", t_f, goals[1])):
            table.add(part, f"tol {tol:g}: ratio ours {how} / Exudyn", t_ours / t_e, "",
                      f"goal <= {goal:g} ({'met' if t_ours <= goal * t_e else 'MISSED'})")
        summary.append((tol, o, of, e, t_o, t_f, t_e))
    return summary


def run(table, args, workdir):
    import exudyn_two_link as ex

    refs = reference(args.cache, args.quick)
    ref = refs["ref"]
    reference_rows(table, "exudyn", refs)
    ours = search_ours(ref, args.quick, min(TOLERANCES))
    exu_runs = []
    if exudyn_available():
        exu_runs = search_exudyn(ref, args.quick, min(TOLERANCES),
                                 solvers=SOLVERS if not args.quick else SOLVERS[:1])
        # Exudyn's finest mesh against the reference
        fine_el = 16 if args.quick else 32
        fine_steps = 8000 if args.quick else 32000
        try:
            t, tip, wall, setup = ex.run(fine_el, fine_steps, "trap2")
            fine_err = tip_error(t, tip, ref)
            table.add("exudyn", f"Exudyn finest ({fine_el} el, {fine_steps} steps, trap2) vs "
                      "reference", fine_err, "m", f"{wall + setup:.1f} s")
        except ValueError as exc:  # TODO: sensor samples of some runs miss the 1e-3 grid
            table.add("exudyn", f"Exudyn finest ({fine_el} el, {fine_steps} steps)", "n/a", "",
                      str(exc))
    else:
        table.add("exudyn", "Exudyn", "not installed", "", "pip install exudyn")
    summary = compare(table, "exudyn", TOLERANCES, ours, exu_runs, two_link_fmu(workdir, args.fmu),
                      2 if args.quick else 5, ref)
    return {"ours": ours, "exudyn": exu_runs, "summary": summary}
