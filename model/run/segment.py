"""One input segment of a simulation in compiled code: the checks before the
integration, the undo buffer, and the outputs and checks after it.

A segment (a co-simulation step, an output interval) from the simulation's time
to ``t_end`` is what :meth:`model.run.simulation.Simulation.advance` and the FMU's
doStep ask for. The integrator's compiled loop (model/run/integrators/base.py, rule 2)
does all of it in one call that touches no Python object (it runs without the
GIL), by calling :func:`begin_chunk` first and returning :func:`end_chunk`:

- before: the requested start time must be the simulation's time, the segment
  must be longer than zero, the inputs finite, and its work within
  ``solver.max_steps`` internal steps and ``solver.max_work`` force evaluations
  times degrees of freedom (refused before any work, nothing changed); the input
  coefficients are the held inputs (torques constant, hub angles extrapolated
  with their rate and acceleration) unless given; the state is copied to the
  undo buffer;
- after: the outputs at the end; the energy balance E - E0 - W_in + W_diss
  judged against the largest energy seen (the energy scale): above
  DIVERGENCE_FRACTION of it the segment diverged; any failure puts the state back
  from the undo buffer (and the outputs with it); else the time moves on, and the
  accuracy watchdog (``solver.energy_tolerance``) and the validity monitor of the
  chord-frame bending measures (the chord deflection and the end tangents' angles to
  the chord) each raise a warning bit once per run.

Long segments run in chunks of about CHUNK_WORK (a few tens of milliseconds): a
chunk that is not the last returns CONTINUE, and the caller calls the loop again,
so that Python can handle a signal (Ctrl-C) between chunks and undo the segment
(:func:`undo_segment`, which also takes back a segment done but not to be kept). Chunks
change nothing in the arithmetic: a chunked segment is bit
for bit the unchunked one.

A sampled run (model.run.simulation.simulate) is a sequence of segments ending at the
times ``S.samples``: each finished segment puts its outputs into the next row of
``S.rows``, is kept, and starts the next (CONTINUE), so that the caller only calls the
loop again, without the Python of a step between the samples; the warnings of all of
them come with the last.

The messages for the codes and bits returned are made in Python
(model/run/simulation.py), from the values recorded here.
"""
from typing import NamedTuple

import numpy as np

from ..physics.compiled import jit_inner
from ..physics.outputs import compute_outputs

#: the energy balance may not exceed this fraction of the energy scale: an unstable
#: explicit step makes it grow without bound, a stable one keeps it at the
#: integrator's error. Measured (python benchmarks/studies/energy_watchdog.py, in
#: benchmarks/results/energy_watchdog.txt, under bending = "five_point"): below 5e-3 on
#: the shipped scenes and the settings of docs/integrators.md; 0.12 (warned) on
#: two_link_torque with a 1e4 N.m torque step on joint1 for 0.05 s at the default RK4
#: step, which diverges at 0.063 s when run on; 0.37 (diverged) with 1e4 N.m on both
#: joints for 0.2 s.
DIVERGENCE_FRACTION = 0.2
#: residuals below this are never judged [J]: when a run starts from rest its energy
#: scale is tiny (1e-23 J in the first milliseconds of spin_up) and any round-off
#: would be a large fraction of it
ENERGY_FLOOR = 1e-9
#: the generalized-alpha method damps the modes it does not resolve by design (the
#: more, the lower rho_inf): it may lose this many times solver.energy_tolerance of
#: the energy scale before the watchdog warns; gains are judged like any method's.
#: Measured: two_link_torque with the benchmark torques at 1 ms loses 0.041 of the
#: scale at rho_inf = 0, 0.012 at 0.5, 0.003 at 0.8 (the default).
DISSIPATIVE_ALLOWANCE = 5.0
#: the chord-frame bending measures (five_point, paper: not the default) linearise the
#: bending of a beam about its chord, and fail as the beam turns away from it. A run
#: warns once above either bound (python benchmarks/studies/bending.py --parts
#: bound,rule, in benchmarks/results/bending.txt):
#: - the largest transverse deflection in the chord frame (|Y| over the beam's nodes,
#:   relative to its length): the cantilever's tip deflection under five_point at 32
#:   elements is 1 % off the elastica at 0.050 under its weight, 0.090 under a tip force;
#: - the largest angle of an end tangent to the chord [rad]: where joint torques bend a
#:   link its end tangents turn about five times as far as it deflects from its chord,
#:   and there the error is set by them and grows with the mesh. On the torque-driven
#:   arm of tests/support/torque_arm.py link 1's flexural displacement under five_point
#:   is 0.40-0.88 % off at 0.058 rad (8 to 64 elements), 1.7-4.2 % at 0.12 and 7-22 %
#:   at 0.25 (the chord deflection there 0.049 L, under the first bound)
CHORD_DEFLECTION_BOUND = 0.05
END_ANGLE_BOUND = 0.05
#: force evaluations x degrees of freedom in one chunk of a segment: about 0.05 s of
#: computing at the 30-40 ns an evaluation costs per degree of freedom (two_link at 8
#: elements: 1.16 us for 32 degrees of freedom), so a Ctrl-C is answered within that
CHUNK_WORK = 1_500_000

# status codes a loop returns besides the integrator's own (integrators/base.py: OK 0,
# NOT_FINITE 1, STEP_UNDERFLOW 2, WORK_LIMIT 4, codes of a method below 16)
CONTINUE = 16        # a chunk is done, the segment is not: call the loop again
DIVERGED = 17        # the energy balance exceeds DIVERGENCE_FRACTION (undone)
OUTPUTS_NOT_FINITE = 18  # the outputs at the end are infinite or NaN (undone)
BAD_INPUT = 19       # an input is not finite (refused; C_DETAIL: which)
WRONG_TIME = 20      # the segment does not start at the simulation's time (refused)
NOT_POSITIVE = 21    # the segment ends before it starts (refused)
TOO_MUCH_WORK = 22   # more than max_steps or max_work (refused; R_NEEDED: how much)
FAILURE = 0xFF       # status & FAILURE: the code; the bits above: warnings
WARN_ENERGY = 1 << 8     # the accuracy watchdog tripped (first time in this run)
WARN_VALIDITY = 1 << 9   # the validity monitor tripped (first time in this run)
WARN_ALL = WARN_ENERGY | WARN_VALIDITY

# S.rec: the simulation's time; the requested segment [start, end]; the energy at the
# start of the run, the energy scale, the largest chord-frame deflection; the residual
# of the last check; the internal step of the segment, its progress (adaptive
# methods); two values a loop carries from one chunk to the next; the work a refused
# segment needed; the time a refused segment was asked to start at; when the
# watchdog tripped and the balance then, when the validity monitor tripped; the largest
# angle of a beam's end tangent to its chord; the energy a diverged segment was judged
# against
(R_TIME, R_START, R_END, R_ENERGY0, R_SCALE, R_CHORD, R_RESIDUAL, R_H, R_TAU, R_CARRY0,
 R_CARRY1, R_NEEDED, R_WORK, R_ENERGY_AT, R_ENERGY_OFF, R_VALIDITY_AT, R_TANGENT,
 R_JUDGED) = range(18)
N_REC = 18
# S.cnt: internal steps and force evaluations of the run; of the current segment; its
# number of steps (fixed-step methods); the next step of the segment; steps per chunk;
# the warnings given in this run (WARN_* bits); detail of a refusal; chunks run; 1
# while a segment is open: started, and neither undone nor kept (see undo_segment);
# a sampled run's rows done and the warnings its segments returned
(C_STEPS, C_EVALS, C_SEG_STEPS, C_SEG_EVALS, C_N, C_NEXT, C_CHUNK, C_WARNED, C_DETAIL,
 C_CHUNKS, C_OPEN, C_SAMPLE, C_SAMPLE_WARN) = range(13)
N_CNT = 13
# S.par: the integrator's dt; 1 for an adaptive method; its largest step; the work
# limits; evaluations per step and per segment; degrees of freedom (positions);
# the watchdog's tolerance; the factor on it for a loss (DISSIPATIVE_ALLOWANCE for a
# method that damps by design, else 1); 1 to monitor the
# chord-frame deflection; 1 to hold the inputs (0: the caller gave u); the work of a
# chunk (CHUNK_WORK)
(P_DT, P_ADAPTIVE, P_LARGEST, P_MAX_STEPS, P_MAX_WORK, P_EVALS_STEP, P_EVALS_SEGMENT,
 P_DOF, P_TOLERANCE, P_LOSS_ALLOWANCE, P_CHORD, P_HOLD, P_CHUNK_WORK) = range(13)
N_PAR = 13


class Record(NamedTuple):
    """What the compiled segment reads and writes besides the model, the work arrays and
    the state; one per simulation (model.run.simulation.Simulation makes it)."""
    u: np.ndarray          # input coefficients of the segment (channels x 3)
    inputs: np.ndarray     # input values, in the model's input_names order
    input_ch: np.ndarray   # per input: its channel and polynomial order in u
    input_order: np.ndarray
    backup: np.ndarray     # the state at the start of the segment (the undo buffer) ...
    rec0: np.ndarray       # ... and the record there
    cnt0: np.ndarray
    outputs: np.ndarray
    table: np.ndarray      # what each output is (model.physics.outputs.output_table)
    energy: np.ndarray     # indices of the six energies (outputs.ENERGIES) in outputs
    inv_length: np.ndarray  # per beam node: 1 / the length of its beam
    rec: np.ndarray        # R_*
    cnt: np.ndarray        # C_*
    par: np.ndarray        # P_*
    samples: np.ndarray    # a sampled run: the end times of its segments ...
    rows: np.ndarray       # ... and the outputs at each (empty: one segment a call)


@jit_inner
def copy_into(dst, src):
    for i in range(src.shape[0]):
        dst[i] = src[i]


# -- before ------------------------------------------------------------------------------
@jit_inner
def begin_chunk(A, W, y, S):
    """Start a chunk; on the first chunk of a segment check and prepare it (see the module
    docstring). Returns OK (0) or a refusal (nothing changed)."""
    if S.cnt[C_NEXT] > 0 or S.rec[R_TAU] > 0.0:
        return 0  # a later chunk: the segment was checked and saved
    start, end, time = S.rec[R_START], S.rec[R_END], S.rec[R_TIME]
    if not abs(start - time) <= 1e-9 * max(1.0, abs(start)):
        return WRONG_TIME
    duration = end - time
    if not duration > 0.0:
        return NOT_POSITIVE
    for k in range(S.inputs.shape[0]):
        if not np.isfinite(S.inputs[k]):
            S.cnt[C_DETAIL] = k
            return BAD_INPUT
    status = plan_steps(S, duration)
    if status != 0:
        return status
    if S.par[P_HOLD] != 0.0:
        hold_inputs(S)
    copy_into(S.backup, y)
    copy_into(S.rec0, S.rec)
    copy_into(S.cnt0, S.cnt)
    S.cnt[C_OPEN] = 1
    S.cnt[C_SEG_STEPS] = 0
    S.cnt[C_SEG_EVALS] = 0
    S.cnt[C_CHUNKS] = 0
    return 0


@jit_inner
def plan_steps(S, duration):
    """Steps of the segment and of a chunk, and the work check: counted for fixed steps,
    a lower bound (the step cap) for an adaptive method."""
    adaptive = S.par[P_ADAPTIVE] != 0.0
    step = S.par[P_LARGEST] if adaptive else S.par[P_DT]
    per_step = S.par[P_EVALS_STEP] * S.par[P_DOF]
    S.cnt[C_CHUNK] = max(1, int(S.par[P_CHUNK_WORK] / per_step))
    if adaptive:
        S.cnt[C_N] = 1
        S.rec[R_H] = duration
        if not (0.0 < step < np.inf):
            return 0  # an adaptive method without a step cap: nothing to count by
        needed = duration / step
    else:
        ratio = duration / step
        n = max(1.0, np.ceil(ratio * (1.0 - 1e-12)))
        needed = n
        if n <= 2.0 * S.par[P_MAX_STEPS]:
            S.cnt[C_N] = int(n)
            S.rec[R_H] = duration / n
    work = needed * per_step + S.par[P_EVALS_SEGMENT] * S.par[P_DOF]
    if needed > S.par[P_MAX_STEPS] or work > S.par[P_MAX_WORK]:
        S.rec[R_NEEDED] = needed
        S.rec[R_WORK] = work
        return TOO_MUCH_WORK
    return 0


@jit_inner
def hold_inputs(S):
    """The held inputs as the segment's coefficients (torques and forces constant, hub
    angles extrapolated with their rate and acceleration)."""
    u = S.u
    for ch in range(u.shape[0]):
        for k in range(3):
            u[ch, k] = 0.0
    for k in range(S.inputs.shape[0]):
        u[S.input_ch[k], S.input_order[k]] = S.inputs[k]


@jit_inner
def chunk(S):
    """The steps k0 .. k1 of this chunk and the step h (fixed-step methods)."""
    k0 = S.cnt[C_NEXT]
    return k0, min(S.cnt[C_N], k0 + S.cnt[C_CHUNK]), S.rec[R_H]


# -- after -------------------------------------------------------------------------------
@jit_inner
def end_chunk(A, W, y, S, status, finished, steps, evaluations):
    """Finish a chunk that took ``steps`` internal steps and ``evaluations`` force
    evaluations and ended with the integrator's ``status``: CONTINUE, or the segment's
    result (see the module docstring)."""
    S.cnt[C_SEG_STEPS] += steps
    S.cnt[C_SEG_EVALS] += evaluations
    S.cnt[C_CHUNKS] += 1
    if status == 0 and not finished:
        return CONTINUE
    S.cnt[C_NEXT] = 0
    S.rec[R_TAU] = 0.0
    duration = S.rec[R_END] - S.rec[R_TIME]
    if status == 0:
        status = check_energy(S, compute_outputs(A, W, y, duration, S.u, S.table, S.outputs))
    if status != 0:
        # back to the start of the segment, outputs included
        copy_into(y, S.backup)
        compute_outputs(A, W, y, 0.0, S.u, S.table, S.outputs)
        S.cnt[C_OPEN] = 0
        return status
    S.cnt[C_STEPS] += S.cnt[C_SEG_STEPS]
    S.cnt[C_EVALS] += S.cnt[C_SEG_EVALS]
    S.rec[R_TIME] = S.rec[R_END]
    return next_sample(S, watchdog(S) | validity(W, S))


@jit_inner
def next_sample(S, warnings):
    """A sampled run's segment is done (see the module docstring): its outputs into the next
    row, and the next segment set up (CONTINUE), or after the last the warnings of all;
    outside a sampled run the segment's ``warnings``."""
    k = S.cnt[C_SAMPLE]
    if k >= S.samples.shape[0]:
        return warnings
    for i in range(S.outputs.shape[0]):
        S.rows[k, i] = S.outputs[i]
    S.cnt[C_SAMPLE] = k + 1
    S.cnt[C_SAMPLE_WARN] |= warnings
    if k + 1 == S.samples.shape[0]:
        return S.cnt[C_SAMPLE_WARN]
    S.cnt[C_OPEN] = 0  # kept
    S.rec[R_START] = S.rec[R_TIME]
    S.rec[R_END] = S.samples[k + 1]
    return CONTINUE


def undo_segment(y, S):
    """Take back the open segment (the state and the record as at its start): one
    abandoned between two chunks, or done but not to be kept. A segment is open from
    its start until it fails (undone then), is undone, or its caller keeps it
    (``S.cnt[C_OPEN] = 0``, the last thing the caller does). Returns whether there was
    anything to undo; the caller then recomputes the outputs, and the integrator undoes
    what it carries itself. (Python: it is rare, and compiled it would cost its own
    compile of the outputs, 3 s of CPU for two_link.)"""
    if S.cnt[C_OPEN] == 0:
        return False  # not started, or refused, undone or kept already
    y[:] = S.backup
    S.rec[:] = S.rec0
    S.cnt[:] = S.cnt0
    S.cnt[C_NEXT] = 0
    S.rec[R_TAU] = 0.0
    return True


@jit_inner
def energy_terms(S):
    """(the balance E - E0 - W_in + W_diss, the sum of the energies' magnitudes) of the
    outputs."""
    o, e = S.outputs, S.energy
    kinetic, elastic, gravity, total = o[e[0]], o[e[1]], o[e[2]], o[e[3]]
    work, dissipated = o[e[4]], o[e[5]]
    balance = total - S.rec[R_ENERGY0] - work + dissipated
    return balance, (abs(kinetic) + abs(elastic) + abs(gravity) + abs(work) +
                     abs(dissipated))


@jit_inner
def check_energy(S, finite):
    """OUTPUTS_NOT_FINITE, DIVERGED (the residual kept in R_RESIDUAL and the energy it
    was judged against, the run's scale or the energies at the segment's end if larger,
    in R_JUDGED; the scale not raised), or 0 and the energy scale follows the largest
    energy seen."""
    if not finite:
        return OUTPUTS_NOT_FINITE
    balance, magnitude = energy_terms(S)
    scale = max(S.rec[R_SCALE], magnitude)
    residual = abs(balance)
    S.rec[R_RESIDUAL] = residual
    if residual > DIVERGENCE_FRACTION * scale + ENERGY_FLOOR:
        S.rec[R_JUDGED] = scale
        return DIVERGED
    S.rec[R_SCALE] = scale
    return 0


@jit_inner
def watchdog(S):
    """WARN_ENERGY the first time in a run that the balance exceeds solver.energy_tolerance
    of the energy scale (DISSIPATIVE_ALLOWANCE times that for a loss under a method that
    damps by design), else 0."""
    if S.cnt[C_WARNED] & WARN_ENERGY:
        return 0
    balance, _ = energy_terms(S)
    allowed = S.par[P_TOLERANCE] * S.rec[R_SCALE]
    if balance < 0.0:
        allowed *= S.par[P_LOSS_ALLOWANCE]
    if abs(balance) <= allowed + ENERGY_FLOOR:
        return 0
    S.rec[R_RESIDUAL] = balance
    S.rec[R_ENERGY_OFF] = balance
    S.rec[R_ENERGY_AT] = S.rec[R_TIME]
    S.cnt[C_WARNED] |= WARN_ENERGY
    return WARN_ENERGY


@jit_inner
def chord_deflection(W, S):
    """Largest transverse deflection of a beam node in its beam's chord frame, relative to
    the beam's length, at the state of the last evaluation."""
    largest = 0.0
    for k in range(S.inv_length.shape[0]):
        largest = max(largest, abs(W.Y[k]) * S.inv_length[k])
    return largest


@jit_inner
def end_angle(W):
    """Largest angle of a beam's end tangent to the beam's chord, at the state of the last
    evaluation."""
    largest = 0.0
    for b in range(W.end_th.shape[0]):
        largest = max(largest, abs(W.end_th[b, 0]), abs(W.end_th[b, 1]))
    return largest


@jit_inner
def validity(W, S):
    """WARN_VALIDITY the first time in a run that a chord-frame bending measure meets a
    deflection above CHORD_DEFLECTION_BOUND or an end tangent more than END_ANGLE_BOUND
    from its chord, else 0."""
    S.rec[R_CHORD] = max(S.rec[R_CHORD], chord_deflection(W, S))
    S.rec[R_TANGENT] = max(S.rec[R_TANGENT], end_angle(W))
    if (S.par[P_CHORD] == 0.0 or S.cnt[C_WARNED] & WARN_VALIDITY
            or (S.rec[R_CHORD] <= CHORD_DEFLECTION_BOUND
                and S.rec[R_TANGENT] <= END_ANGLE_BOUND)):
        return 0
    S.cnt[C_WARNED] |= WARN_VALIDITY
    S.rec[R_VALIDITY_AT] = S.rec[R_TIME]
    return WARN_VALIDITY


def configure(S, integrator, model):
    """S.par from the simulation's bound integrator (its step, once dt = 0 is resolved)
    and its model's scene."""
    solver = model.scene.solver
    P = S.par
    P[P_DT], P[P_ADAPTIVE] = integrator.dt, float(integrator.adaptive)
    P[P_LARGEST] = integrator.largest_step
    P[P_MAX_STEPS], P[P_MAX_WORK] = solver.max_steps, solver.max_work
    P[P_EVALS_STEP] = integrator.evaluations_per_step
    P[P_EVALS_SEGMENT] = integrator.evaluations_per_segment
    P[P_DOF] = model.arrays.n_q
    P[P_TOLERANCE] = solver.energy_tolerance
    damps = getattr(integrator, "rho_inf", 1.0) < 1.0
    P[P_LOSS_ALLOWANCE] = DISSIPATIVE_ALLOWANCE if damps else 1.0
    P[P_CHORD] = float(model.arrays.chord_floor)  # a chord-frame floor (schema.py)
    P[P_HOLD] = 1.0


def new_record(model, u, inputs, outputs, table, energy):
    """The segment data of a simulation (its settings are filled in by the Simulation)."""
    A = model.arrays
    ch, order = (np.array([c for c, _ in model.channel_of_input], dtype=np.int64),
                 np.array([o for _, o in model.channel_of_input], dtype=np.int64))
    par = np.zeros(N_PAR)
    par[P_CHUNK_WORK] = CHUNK_WORK
    return Record(u=u, inputs=inputs, input_ch=ch, input_order=order,
                   backup=np.zeros(model.n_state), rec0=np.zeros(N_REC),
                   cnt0=np.zeros(N_CNT, dtype=np.int64), outputs=outputs, table=table,
                   energy=np.asarray(energy, dtype=np.int64),
                   inv_length=np.repeat(1.0 / A.beam_L, np.diff(A.beam_off)),
                   rec=np.zeros(N_REC), cnt=np.zeros(N_CNT, dtype=np.int64), par=par,
                   samples=np.zeros(0), rows=np.zeros((0, outputs.shape[0])))
