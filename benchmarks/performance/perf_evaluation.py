"""Part ``eval``: the cost of one evaluation (forces + mass solve).

Inside the compiled fixed-step loops (RK4 and Verlet, called through their
compiled entry points), at 8 and 32 elements per beam, for the paper's
discretisation (three-point slopes, consistent mass, chord axial measure) and the
default one (five-point slopes, Hermite mass, stretch), and the default with the
geometrically exact bending (``bending = "exact"``, its cost relative to the
default's: target at most 1.5); and one ``kernels.evaluate`` called from Python.
Times are the CPU time of the working thread (the wall time is noted beside it).
Then the cost of the manipulator parts: a body (its rank-two mass term) and a rotor
(rank one) on two_link_torque at 8 elements per beam, from the difference to the
same scene without them; and the cost per evaluation of the manipulator scenes
single_link and two_link_payload as shipped.
"""
import copy
import time
import tomllib

import _setup  # noqa: F401,I001  (the environment: before numpy loads BLAS)
import model
from _models import DISCRETISATIONS, limit, load
from _setup import ROOT
from _timing import best_cpu_of
from model.physics.compiled import entry_point
from model.physics.kernels import evaluate

TARGET_US = {8: 1.5, 32: 2.7}  # us per evaluation at 8 and 32 elements per beam
EXACT_RATIO = 1.5  # the exact bending's cost per evaluation at most this times the default's
BODY_TARGET_US = 0.3  # us per body per evaluation at 8 elements per beam


def loop_cost(m, method, dt, target_seconds=0.05, repeats=7):
    """Seconds per step of a method's compiled loop (best of repeats): one segment of
    many steps, so that its outputs and checks at the end are a negligible part."""
    sim = model.Simulation(m, method, dt)
    t = time.perf_counter()
    sim.advance(100 * dt)
    per = max((time.perf_counter() - t) / 100, 1e-8)
    n = max(50, int(target_seconds / per))

    def once():
        sim.reset()
        sim.advance(n * dt)
        return 0

    cpu, wall, _ = best_cpu_of(once, repeats)
    return cpu / n, wall / n


def python_evaluate_cost(m, repeats=7, n=20000):
    """Seconds per kernels.evaluate called from Python through its compiled entry point."""
    sim = model.Simulation(m, "rk4", 1e-4)
    A, W, y, u = m.arrays, sim.work, sim.state, sim.u
    q, v, phi = y[m.slice_q].copy(), y[m.slice_v].copy(), y[m.slice_phi].copy()
    ev = entry_point(evaluate, A, W, 0.0, q, v, u, phi, False)

    def once():
        for _ in range(n):
            ev(A, W, 0.0, q, v, u, phi, False)

    cpu, _, _ = best_cpu_of(once, repeats)
    return cpu / n


def parts_models():
    """two_link_torque at 8 elements per beam: bare, with a payload on beam2's end, and
    with rotors on both joints."""
    raw = tomllib.loads((ROOT / "scenes" / "two_link_torque.toml").read_text())
    for beam in raw["beams"].values():
        beam["elements"] = 8
    body = copy.deepcopy(raw)
    body["bodies"] = {"payload": {"attach": "beam2.end", "mass": 1.0, "inertia": 1e-3,
                                  "offset": [0.05, 0.0]}}
    rotors = copy.deepcopy(raw)
    for joint in rotors["joints"].values():
        joint.update(rotor_inertia=1e-4, gear_ratio=50.0)
    return {name: model.assemble(model.scene_from_dict(r))
            for name, r in (("bare", raw), ("body", body), ("rotors", rotors))}


def parts_cost(table, repeats):
    models = parts_models()
    dt = 0.5 * limit(models["bare"])
    # interleaved rounds, the best of each: the differences are a fraction of the whole
    us = {name: float("inf") for name in models}
    for _ in range(5):
        for name, m in models.items():
            us[name] = min(us[name], loop_cost(m, "rk4", dt, repeats=repeats)[0] / 4 * 1e6)
    per_body = us["body"] - us["bare"]
    table.add("eval", "RK4 loop, two_link_torque 8 el/beam, bare", us["bare"], "us/eval")
    table.add("eval", "a body (payload with offset and inertia)", per_body, "us/body/eval",
              f"target <= {BODY_TARGET_US} ({'met' if per_body <= BODY_TARGET_US else 'MISSED'})")
    table.add("eval", "a motor rotor (two rotors / 2)", (us["rotors"] - us["bare"]) / 2,
              "us/rotor/eval")


def part_scenes_cost(table, repeats):
    for name in ("single_link", "two_link_payload"):
        m = model.assemble(model.load_scene(ROOT / "scenes" / f"{name}.toml"))
        us, wall = loop_cost(m, "rk4", 0.5 * limit(m), repeats=repeats)
        elements = "/".join(str(b.elements) for b in m.scene.beams.values())
        table.add("eval", f"RK4 loop, {name} ({elements} el)", us / 4 * 1e6, "us/eval",
                  f"wall {wall / 4 * 1e6:.3g}")


def run(table, args, workdir):
    quick = args.quick
    repeats = 3 if quick else 15
    parts_cost(table, repeats)
    part_scenes_cost(table, repeats)
    out = {}
    for el in (8, 32):
        for disc in DISCRETISATIONS:
            m = load(el, disc)
            dt = 0.5 * limit(m)
            rk4, rk4_wall = loop_cost(m, "rk4", dt, repeats=repeats)
            verlet, _ = loop_cost(m, "verlet", 0.5 * limit(m, "verlet"), repeats=repeats)
            py = python_evaluate_cost(m, repeats=repeats, n=5000 if quick else 20000)
            us = rk4 / 4 * 1e6
            out[(el, disc)] = us
            target = TARGET_US[el]
            table.add("eval", f"RK4 loop, {el} el/beam, {disc}", us, "us/eval",
                      f"target <= {target} ({'met' if us <= target else 'MISSED'}); "
                      f"wall {rk4_wall / 4 * 1e6:.3g}")
            table.add("eval", f"Verlet loop, {el} el/beam, {disc}", verlet * 1e6, "us/eval")
            table.add("eval", f"evaluate() from Python, {el} el/beam, {disc}", py * 1e6,
                      "us/call", "one call through the entry point")
        m = load(el, "default", bending="exact")
        us = loop_cost(m, "rk4", 0.5 * limit(m), repeats=repeats)[0] / 4 * 1e6
        out[(el, "exact")] = us
        ratio = us / out[(el, "default")]
        table.add("eval", f"RK4 loop, {el} el/beam, default with bending = exact", us, "us/eval",
                  f"{ratio:.2f} x the default (target <= {EXACT_RATIO}: "
                  f"{'met' if ratio <= EXACT_RATIO else 'MISSED'})")
    return out


def out_of_reach_cost(table, label, add_part, assert_idle, goal, repeats=7, rounds=5):
    """What a part out of reach costs per evaluation: two_link (4 and 8 elements per beam)
    without and with it (``add_part(raw)`` adds it to the scene's dict), both RK4 loops
    timed in alternating rounds (best of each), after ``assert_idle(sim)`` has checked
    over 2 s that the part never acted."""
    raw = tomllib.loads((ROOT / "scenes" / "two_link.toml").read_text())
    for elements in (4, 8):
        for beam in raw["beams"].values():
            beam["elements"] = elements
        with_part = copy.deepcopy(raw)
        add_part(with_part)
        models = {"without": model.assemble(model.scene_from_dict(copy.deepcopy(raw))),
                  "with": model.assemble(model.scene_from_dict(with_part))}
        dt = 1e-4  # stable for both at 8 elements per beam
        sim = model.Simulation(models["with"], "rk4", dt)
        sim.advance(2.0)
        assert_idle(sim)
        us = {name: float("inf") for name in models}
        for _ in range(rounds):
            for name, m in models.items():
                us[name] = min(us[name], loop_cost(m, "rk4", dt, repeats=repeats)[0] / 4 * 1e6)
        ratio = us["with"] / us["without"]
        table.add("cost", f"RK4 loop, two_link {elements} el/beam, none", us["without"],
                  "us/eval")
        table.add("cost", f"RK4 loop, two_link {elements} el/beam, {label(models['with'])}",
                  us["with"], "us/eval", f"{ratio:.3f} x (goal <= {goal}: "
                                         f"{'met' if ratio <= goal else 'MISSED'})")
