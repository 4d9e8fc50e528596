"""Random FMI call sequences through ctypes, run in a fresh process (tests/fmu/test_fmu_fuzz.py):

    python tests/support/fmu_fuzz.py FMU2_FOLDER FMU3_FOLDER SEED CALLS
    python tests/support/fmu_fuzz.py FMU2_FOLDER FMU3_FOLDER nulls

Each call goes to one of the live instances of two unpacked FMUs of one scene (FMI 2.0 and
3.0; co-simulation and Model Exchange; an FMI 2.0 instance of the 3.0 FMU's library and an
FMI 3.0 one of the 2.0 FMU's too), through the functions of the instance's FMI version, with
arguments that are right most of the time and wrong on purpose otherwise: a NULL array with
a non-zero count, counts that do not match (nValues, the number of states, nSeed, the
number of dependencies, a serialization buffer too small), value references that do not
exist or are of another type, non-finite and huge values, and handles that are not a live
instance of that version (the other version's, a freed one, NULL, an FMU state). After
each call it checks what the FMI standard and the FMU's documentation promise:

- a call the FMI state machine does not allow in the instance's state, or one whose
  arguments are wrong on purpose, is refused (fmi2Error / fmi3Error);
- a refused call changes nothing: the instance's serialized FMU state is byte for byte
  what it was before, and the state machine stays where it was;
- no call that returns OK or a warning hands back a non-finite number (the inputs and
  parameters the master set are its own values, and not checked);
- every message the FMU logs is UTF-8 text.

A crash or a hang shows as the process dying or not ending (the test's timeout). Prints one
JSON line of counts on success; on a violation, prints it with the calls before it and
exits 1."""
import collections
import ctypes as C
import faulthandler
import json
import math
import random
import sys
from pathlib import Path

import fmpy

OK, WARNING, DISCARD, ERROR, FATAL = range(5)
P = C.c_void_p
SZ = C.c_size_t
U32 = C.c_uint32
D = C.c_double
I = C.c_int
B = C.c_bool

# -- the states each function is allowed in, by the FMI standards ------------------------------
# FMI 2.0 (sections 3.2.3 and 4.2.4; as the Reference FMUs' FMI 2.0 masks): instantiated I,
# initializationMode N, eventMode V, continuousTimeMode K, stepComplete C, stepFailed F,
# terminated T, error E. FMI 3.0 (section 2.3; as the Reference FMUs' fmi3Functions.c):
# the same letters, stepMode S; E, the state after a failed initialization, allows what
# FMI 2.0's error state does.
ALLOWED2 = {
    "cs": {"fmi2SetDebugLogging": "INCFTE", "fmi2SetupExperiment": "I",
           "fmi2EnterInitializationMode": "I", "fmi2ExitInitializationMode": "N",
           "fmi2Terminate": "CF", "fmi2Reset": "INCFTE", "get": "NCFTE", "set": "INC",
           "state": "INCFTE", "fmi2GetDirectionalDerivative": "NCFTE", "fmi2DoStep": "C",
           "status": "CFT"},
    "me": {"fmi2SetDebugLogging": "INVKTE", "fmi2SetupExperiment": "I",
           "fmi2EnterInitializationMode": "I", "fmi2ExitInitializationMode": "N",
           "fmi2Terminate": "VK", "fmi2Reset": "INVKTE", "get": "NVKTE", "setReal": "INVK",
           "set": "INV", "state": "INVKTE", "fmi2GetDirectionalDerivative": "NVKTE",
           "fmi2EnterEventMode": "VK", "fmi2NewDiscreteStates": "V",
           "fmi2EnterContinuousTimeMode": "V", "fmi2CompletedIntegratorStep": "K",
           "fmi2SetTime": "VK", "fmi2SetContinuousStates": "K", "fmi2GetEventIndicators": "NVKTE",
           "fmi2GetContinuousStates": "NVKTE", "fmi2GetDerivatives": "VKTE",
           "fmi2GetNominalsOfContinuousStates": "IVKTE"},
}
ALLOWED3 = {
    "cs": {"fmi3SetDebugLogging": "INSTE", "fmi3EnterInitializationMode": "I",
           "fmi3ExitInitializationMode": "N", "fmi3Terminate": "S", "fmi3Reset": "INSTE",
           "get": "INSTE", "setReal": "INST", "set": "INST", "state": "INSTE",
           "fmi3GetDirectionalDerivative": "NSTE", "fmi3DoStep": "S", "dependencies": "INSTE"},
    "me": {"fmi3SetDebugLogging": "INVKTE", "fmi3EnterInitializationMode": "I",
           "fmi3ExitInitializationMode": "N", "fmi3EnterEventMode": "K", "fmi3Terminate": "VK",
           "fmi3Reset": "INVKTE", "get": "INVKTE", "setReal": "INVKT", "set": "INVT",
           "state": "INVKTE", "fmi3GetDirectionalDerivative": "NVKTE",
           "fmi3UpdateDiscreteStates": "V", "fmi3EnterContinuousTimeMode": "V",
           "fmi3CompletedIntegratorStep": "K", "fmi3SetTime": "VK",
           "fmi3SetContinuousStates": "K", "fmi3GetContinuousStateDerivatives": "NVKTE",
           "fmi3GetEventIndicators": "NVKTE", "fmi3GetContinuousStates": "NVKTE",
           "fmi3GetNominalsOfContinuousStates": "NVKTE", "count": "INVKTE",
           "dependencies": "INVKTE"},
}
STATE_LETTER = {"instantiated": "I", "initializationMode": "N", "eventMode": "V",
                "continuousTimeMode": "K", "stepComplete": "C", "stepFailed": "F",
                "stepMode": "S", "terminated": "T", "error": "E"}
TYPES3 = ["Float32", "Float64", "Int8", "UInt8", "Int16", "UInt16", "Int32", "UInt32", "Int64",
          "UInt64", "Boolean", "String"]
CTYPE3 = {"Float32": C.c_float, "Float64": D, "Int8": C.c_int8, "UInt8": C.c_uint8,
          "Int16": C.c_int16, "UInt16": C.c_uint16, "Int32": C.c_int32, "UInt32": C.c_uint32,
          "Int64": C.c_int64, "UInt64": C.c_uint64, "Boolean": B, "String": C.c_char_p}
CTYPE2 = {"Real": D, "Integer": I, "Boolean": I, "String": C.c_char_p}
LOG2 = C.CFUNCTYPE(None, P, C.c_char_p, I, C.c_char_p, C.c_char_p, C.c_char_p)
LOG3 = C.CFUNCTYPE(None, P, I, C.c_char_p, C.c_char_p)


class Callbacks2(C.Structure):
    _fields_ = [("logger", LOG2), ("allocateMemory", P), ("freeMemory", P),
                ("stepFinished", P), ("componentEnvironment", P)]


def addr(buffer):
    """The address of a ctypes buffer, or None (NULL)."""
    return None if buffer is None else C.addressof(buffer)


class Violation(Exception):
    pass


class Fmu:
    """An unpacked FMU's library and what the fuzzer needs of its model description."""

    def __init__(self, folder):
        self.folder = Path(folder)
        md = fmpy.read_model_description(str(self.folder / "modelDescription.xml"))
        self.version = int(md.fmiVersion[0])
        self.token = md.guid
        identifier = (md.coSimulation or md.modelExchange).modelIdentifier
        platform = "linux64" if self.version == 2 else "x86_64-linux"
        self.lib = C.CDLL(str(self.folder / "binaries" / platform / f"{identifier}.so"))
        self.resources = str(self.folder / "resources")
        self.nx = md.numberOfContinuousStates
        # value references by what they are (FMI 2.0 type names)
        self.kinds = collections.defaultdict(list)
        self.start = {}
        types = {"Float64": "Real", "Int32": "Integer"}
        for v in md.modelVariables:
            t = types.get(v.type, v.type)
            self.kinds[(t, v.causality)].append(v.valueReference)
            self.start[v.valueReference] = v.start
        self.n_vars = len(md.modelVariables) - (1 if self.version == 3 else 0)
        self.outputs_and_states = [v.valueReference for v in md.modelVariables
                                   if v.type in ("Real", "Float64") and v.causality in
                                   ("output", "local")]
        self.inputs = self.kinds[("Real", "input")]
        self.knowns = [d.variable.derivative.valueReference for d in md.derivatives] + self.inputs
        self.unknowns = [d.variable.valueReference for d in md.derivatives] + \
            self.kinds[("Real", "output")]


class Inst:
    """A live instance and its place in the FMI state machine, as the fuzzer follows it."""

    def __init__(self, fmu, version, interface, handle):
        self.fmu, self.version, self.interface, self.handle = fmu, version, interface, handle
        self.state, self.time, self.start, self.initialized = "instantiated", None, 0.0, False
        self.saved = {}  # FMU state handle -> (initialized, time, start time)

    @property
    def running(self):
        if self.interface == "me":
            return "eventMode"
        return "stepComplete" if self.version == 2 else "stepMode"

    def allowed(self, name, family):
        """The standard allows the call ``name`` (of ``family``) in the instance's state."""
        table = (ALLOWED2 if self.version == 2 else ALLOWED3)[self.interface]
        key = {"values": "get" if "Get" in name else "setReal" if name.endswith(
            ("SetReal", "SetFloat64", "SetFloat32")) else "set"}.get(family, family)
        if key == "setReal" and key not in table:
            key = "set"
        if key not in ("get", "set", "setReal", "state", "status", "count", "dependencies"):
            key = name
        return STATE_LETTER[self.state] in table.get(key, "")


class Fuzzer:
    def __init__(self, rng, fmu2, fmu3):
        self.rng = rng
        self.fmus = {2: fmu2, 3: fmu3}
        # freed instances and states, by library (handles are numbers of each library's own)
        self.live = []
        self.stale = collections.defaultdict(list)
        self.stale_states = collections.defaultdict(list)
        self.history = collections.deque(maxlen=30)
        self.counts = collections.Counter()
        self.messages = []
        self.logged_violation = None
        self._log2 = LOG2(self._on_log2)
        self._log3 = LOG3(self._on_log3)
        libc = C.CDLL(None)
        self.callbacks = Callbacks2(self._log2, C.cast(libc.calloc, P), C.cast(libc.free, P),
                                    None, None)
        self.serialized = {}  # bytes -> (initialized, time) of states the fuzzer serialized

    # -- the FMU's log ----------------------------------------------------------------------
    def _message(self, status, text):
        """A message (raising in a ctypes callback is lost: the call's end raises it)."""
        try:
            decoded = text.decode("utf-8") if text else ""
            if not decoded or "(no text)" in decoded:
                self.logged_violation = f"an empty message: {decoded!r}"
        except UnicodeDecodeError:
            decoded = repr(text)
            self.logged_violation = f"a message that is not UTF-8: {text!r}"
        self.messages.append((status, decoded))
        del self.messages[:-5]

    def _on_log2(self, env, name, status, category, fmt, text):
        self._message(status, text)

    def _on_log3(self, env, status, category, text):
        self._message(status, text)

    # -- calls -----------------------------------------------------------------------------
    def call(self, fmu, name, restype, argtypes, *args):
        f = getattr(fmu.lib, name)
        f.restype, f.argtypes = restype, argtypes
        self.history.append(f"{name}{tuple(a if isinstance(a, (int, float, bytes, type(None))) else type(a).__name__ for a in args)}")
        self.counts[name] += 1
        result = f(*args)
        if self.logged_violation:
            raise Violation(self.logged_violation)
        return result

    def handle_for(self, inst):
        """The handle a call on ``inst`` is given: (handle, True if it is the instance's own);
        mostly its own, else the other version's instance, a freed one, NULL or a state."""
        r = self.rng.random()
        if r > 0.1:
            return inst.handle, True
        others = [o.handle for o in self.live if o.version != inst.version and o.fmu is inst.fmu]
        pool = others + self.stale[inst.fmu][-3:] + [None] + list(inst.saved)[:1] + \
            self.stale_states[inst.fmu][-1:]
        return self.rng.choice(pool), False

    def snapshot(self, inst):
        """The serialized FMU state of a live instance (through its own version's functions)."""
        v = inst.version
        names = ("fmi2GetFMUstate", "fmi2SerializedFMUstateSize", "fmi2SerializeFMUstate",
                 "fmi2FreeFMUstate") if v == 2 else \
            ("fmi3GetFMUState", "fmi3SerializedFMUStateSize", "fmi3SerializeFMUState",
             "fmi3FreeFMUState")
        state, size = P(), SZ()
        if self.call(inst.fmu, names[0], I, [P, P], inst.handle, C.byref(state)) > WARNING:
            raise Violation(f"{names[0]} refused on a live instance in state {inst.state}")
        self.call(inst.fmu, names[1], I, [P, P, P], inst.handle, state, C.byref(size))
        data = (C.c_char * size.value)()
        self.call(inst.fmu, names[2], I, [P, P, P, SZ], inst.handle, state, data, size.value)
        self.call(inst.fmu, names[3], I, [P, P], inst.handle, C.byref(state))
        return data.raw

    def one(self):
        rng = self.rng
        if not self.live or (len(self.live) < 4 and rng.random() < 0.015):
            return self.instantiate()
        inst = rng.choice(self.live)
        if rng.random() < 0.01:
            return self.free(inst)
        calls = CALLS[inst.version]
        if rng.random() < 0.6:  # mostly what the state allows, to get deep into the run
            calls = [(n, f) for n, f in calls if inst.allowed(n, f)] or calls
        name, family = rng.choices(calls, [WEIGHT.get(n[4:], 1.0) for n, _ in calls])[0]
        handle, own = self.handle_for(inst)
        before = self.snapshot(inst) if rng.random() < 0.5 else None
        foreign = [o for o in self.live if o.handle == handle and o is not inst and
                   o.fmu is inst.fmu]
        foreign_before = self.snapshot(foreign[0]) if foreign else None
        state_before = inst.state
        allowed = inst.allowed(name, family)
        status, bad, values = getattr(self, "c_" + family)(inst, name, handle)
        self.counts[f"status{status}"] += 1
        if status <= WARNING:
            self.counts[f"ok {name}"] += 1
        refused = status >= ERROR
        if (bad or not own or not allowed) and not refused:
            raise Violation(f"{name} returned {status}: wrong arguments (bad={bad}, own "
                            f"handle={own}) or a state that does not allow it "
                            f"({inst.state})")
        if not own:
            if foreign and self.snapshot(foreign[0]) != foreign_before:
                raise Violation(f"{name} on another instance's handle changed that instance")
            return
        if refused:
            # a failed initialization is the one refusal that moves on: to the error state
            if inst.state != state_before and not name.endswith("ExitInitializationMode"):
                raise Violation(f"{name} was refused ({status}) but moved to {inst.state}")
            if before is not None and inst.state == state_before and \
                    self.snapshot(inst) != before:
                raise Violation(f"{name} was refused ({status}) but changed the instance")
            return
        for v in values:
            if not math.isfinite(v):
                raise Violation(f"{name} returned {status} with a non-finite value {v!r}")

    # -- instances -------------------------------------------------------------------------
    def instantiate(self):
        rng = self.rng
        kinds = [(v, i) for v in (2, 3) for i in ("cs", "me")]  # the fewest live most often
        live = collections.Counter((o.version, o.interface) for o in self.live)
        version, interface = rng.choices(kinds, [1 / (1 + 3 * live[k]) for k in kinds])[0]
        fmu = self.fmus[version] if rng.random() < 0.8 else self.fmus[5 - version]
        self.instantiate_as(fmu, version, interface, rng.random() < 0.2)

    def instantiate_as(self, fmu, version, interface, wrong=False, name=None):
        """An instance of ``fmu`` through the FMI ``version`` functions (``wrong``: with an
        argument that is wrong on purpose, which must fail the instantiation)."""
        rng = self.rng
        token, bad = fmu.token.encode(), False
        if wrong and rng.random() < 0.5:
            token, bad = b"{not-this-fmu}", True
        name = name or rng.choice((b"fuzz", b"fuzz \xc3\xa9", b"fuzz \xff\xfe bytes", b""))
        if version == 2:
            location = ("file://" + fmu.resources).encode()
            if wrong and rng.random() < 0.25:
                location, bad = ("file://" + fmu.resources + "/flexbeam_runtime.cfg").encode(), True
            kind = 0 if interface == "me" else 1
            if wrong and rng.random() < 0.25:
                kind, bad = 7, True
            handle = self.call(fmu, "fmi2Instantiate", P, [C.c_char_p, I, C.c_char_p, C.c_char_p,
                                                         P, I, I], name, kind, token, location,
                               C.byref(self.callbacks), 0, rng.random() < 0.5)
        else:
            path = fmu.resources.encode()
            if wrong and rng.random() < 0.25:
                path, bad = (fmu.resources + "/missing").encode(), True
            if interface == "me":
                handle = self.call(fmu, "fmi3InstantiateModelExchange", P,
                                   [C.c_char_p, C.c_char_p, C.c_char_p, B, B, P, LOG3], name,
                                   token, path, False, rng.random() < 0.5, None, self._log3)
            else:
                event_mode = wrong and rng.random() < 0.25
                bad = bad or event_mode
                handle = self.call(fmu, "fmi3InstantiateCoSimulation", P,
                                   [C.c_char_p, C.c_char_p, C.c_char_p, B, B, B, B, P, SZ, P,
                                    LOG3, P], name, token, path, False, rng.random() < 0.5,
                                   event_mode, False, None, 0, None, self._log3, None)
        if bad and handle:
            raise Violation(f"an instantiation with a wrong argument gave an instance")
        if not bad and not handle:
            raise Violation(f"the instantiation failed: {self.messages[-2:]}")
        if handle:
            self.live.append(Inst(fmu, version, interface, handle))

    def free(self, inst):
        name = f"fmi{inst.version}FreeInstance"
        if self.rng.random() < 0.2:  # a handle that is not this version's live instance
            handle, _ = self.handle_for(inst)
            if handle != inst.handle:
                others = [o for o in self.live if o.handle == handle and o.fmu is inst.fmu]
                before = [self.snapshot(o) for o in others]
                self.call(inst.fmu, name, None, [P], handle)
                if [self.snapshot(o) for o in others] != before:
                    raise Violation(f"{name} of another version's instance changed it")
                return
        self.call(inst.fmu, name, None, [P], inst.handle)
        self.live.remove(inst)
        self.stale[inst.fmu].append(inst.handle)
        self.stale_states[inst.fmu] += list(inst.saved)

    # -- argument drawing ------------------------------------------------------------------
    def refs(self, inst, typ, settable):
        """(value references, wrong on purpose) for a Get or Set of FMI 2.0 type ``typ``."""
        rng, fmu = self.rng, inst.fmu
        if typ == "Real":  # FMI 3.0's time: the value reference after the slave's variables
            good = fmu.inputs + fmu.kinds[("Real", "parameter")] if settable else \
                fmu.outputs_and_states + fmu.inputs + fmu.kinds[("Real", "parameter")] + \
                ([fmu.n_vars] if inst.version == 3 else [])
        else:
            good = fmu.kinds[(typ, "parameter")]
        if settable and inst.state not in ("instantiated", "initializationMode"):
            good = [vr for vr in good if vr in fmu.inputs]
        n = rng.choice((0, 1, 1, 2, 3, 5))
        if good and rng.random() < 0.85:
            return [rng.choice(good) for _ in range(n)], False
        wrong = [fmu.n_vars + 1, 0xFFFFFFFF, fmu.n_vars, rng.randrange(fmu.n_vars + 2)]
        vrs = [rng.choice(good + wrong) if good else rng.choice(wrong) for _ in range(n)]
        return vrs, any(vr not in good for vr in vrs)

    def real_value(self, inst, vr):
        rng = self.rng
        r = rng.random()
        if r < 0.03:
            return rng.choice((math.nan, math.inf, -math.inf, 1e300))
        try:
            base = float(inst.fmu.start.get(vr))
        except (TypeError, ValueError):  # no start, or not a Real (wrong on purpose)
            base = 0.0
        return base * rng.choice((1.0, 1.0, 0.9, 1.1, 2.0)) if vr not in inst.fmu.inputs \
            else rng.uniform(-5.0, 5.0)

    def other_value(self, inst, typ, vr):
        rng = self.rng
        start = inst.fmu.start.get(vr)
        if typ == "Integer":
            return int(start) + rng.choice((0, 0, 1, -1))
        return rng.choice((start.encode(),) * 8 + (b"bogus", b"\xff\xfe"))

    def counted(self, n):
        """A count for an array of n values: n, or (wrong on purpose) another one."""
        if self.rng.random() < 0.9:
            return n, False
        return n + self.rng.choice((1, -1 if n else 2, 3)), True

    def array(self, ctype, n, values=None):
        """A buffer of n values (room for a few more), or NULL (wrong on purpose if n > 0)."""
        if self.rng.random() < 0.05:
            return None, n > 0
        buffer = (ctype * (n + 4))()
        for i, v in enumerate(values or []):
            buffer[i] = v
        return buffer, False

    # -- the families of calls -------------------------------------------------------------
    def c_plain(self, inst, name, handle):
        status = self.call(inst.fmu, name, I, [P], handle)
        if status <= WARNING and handle == inst.handle:
            self.transition(inst, name, status)
        elif status >= ERROR and handle == inst.handle and name.endswith("ExitInitializationMode") \
                and inst.state == "initializationMode":
            inst.state = "error"
        return status, False, []

    def transition(self, inst, name, status):
        base = name[4:]
        if base == "EnterInitializationMode":
            inst.state = "initializationMode"
        elif base == "ExitInitializationMode":
            inst.state, inst.time, inst.initialized = inst.running, inst.start, True
        elif base == "Terminate":
            inst.state = "terminated"
        elif base == "Reset":
            inst.state, inst.time, inst.start, inst.initialized = "instantiated", None, 0.0, False
        elif base == "EnterEventMode":
            inst.state = "eventMode"
        elif base == "EnterContinuousTimeMode":
            inst.state = "continuousTimeMode"

    def c_setup(self, inst, name, handle):
        rng = self.rng
        start = rng.choice((0.0, 0.0, 0.5, -2.0, math.nan, math.inf, -math.inf, 1e300, -1e300))
        tolerance = rng.choice((1e-6, 1e-3, 0.0, -1.0, math.nan))
        bad = not math.isfinite(start) or abs(start) >= 1e300
        if inst.version == 2:
            status = self.call(inst.fmu, name, I, [P, I, D, D, I, D], handle,
                               rng.random() < 0.5, tolerance, start, 0, 0.0)
        else:
            status = self.call(inst.fmu, name, I, [P, B, D, D, B, D], handle,
                               rng.random() < 0.5, tolerance, start, False, 0.0)
        if status <= WARNING and handle == inst.handle:
            inst.start = start
            self.transition(inst, name, status)
        return status, bad, []

    def c_values(self, inst, name, handle):
        typ = name[7:]
        setting = name[4:7] == "Set"
        if inst.version == 3:
            typ2 = {"Float64": "Real", "Int32": "Integer"}.get(typ, typ)
            ctype = CTYPE3[typ]
        else:
            typ2, ctype = typ, CTYPE2[typ]
        vrs, bad = self.refs(inst, typ2 if typ2 in ("Real", "Integer", "String") else "none",
                             setting)
        n = len(vrs)
        vr_array, null_vr = self.array(U32, n, vrs)
        values = None
        if setting:
            if typ2 == "Real":
                values = [self.real_value(inst, vr) for vr in vrs]
            elif typ2 in ("Integer", "String"):
                good = inst.fmu.kinds[(typ2, "parameter")]
                values = [self.other_value(inst, typ2, vr) if vr in good else
                          0 if typ2 == "Integer" else b"x" for vr in vrs]
                if typ2 == "String" and values and self.rng.random() < 0.05:
                    values[0] = None  # a NULL string
                bad = bad or (typ2 == "String" and any(v in (b"\xff\xfe", None)
                                                       for v in values))
            else:
                values = [0] * n
        value_array, null_values = self.array(ctype, n, values)
        args = [handle, addr(vr_array), n, addr(value_array)]
        argtypes = [P, P, SZ, P]
        if inst.version == 3:
            n_values, wrong_count = self.counted(n)
            args.append(n_values)
            argtypes.append(SZ)
            bad = bad or wrong_count
        bad = bad or null_vr or null_values
        status = self.call(inst.fmu, name, I, argtypes, *args)
        out = []
        if status <= WARNING and not setting and typ2 == "Real":
            out = [value_array[i] for i, vr in enumerate(vrs)
                   if vr not in inst.fmu.inputs and vr not in inst.fmu.kinds[("Real", "parameter")]]
        if status <= WARNING and not setting and typ2 == "String":
            for i in range(n):
                value_array[i].decode("utf-8")  # a readable string
        return status, bad, out

    def c_state(self, inst, name, handle):
        """An FMU state function: save, restore, free, size, serialize, deserialize."""
        rng, v = self.rng, inst.version
        what = name[4:]
        mine = list(inst.saved)
        others = [s for o in self.live if o is not inst and o.fmu is inst.fmu for s in o.saved]
        others += self.stale_states[inst.fmu]
        pick = rng.choice(mine) if mine and rng.random() < 0.85 else \
            rng.choice(others + [None])
        bad = pick not in inst.saved
        if what in ("GetFMUstate", "GetFMUState"):
            state = P()
            null = rng.random() < 0.05
            status = self.call(inst.fmu, name, I, [P, P], handle, None if null else C.byref(state))
            if status <= WARNING and handle == inst.handle:
                inst.saved[state.value] = (inst.initialized, inst.time, inst.start)
            return status, null, []
        if what in ("SetFMUstate", "SetFMUState"):
            status = self.call(inst.fmu, name, I, [P, P], handle, pick)
            if status <= WARNING and handle == inst.handle:
                inst.initialized, inst.time, inst.start = inst.saved[pick]
                inst.state = inst.running if inst.initialized else "instantiated"
            return status, bad, []
        if what in ("FreeFMUstate", "FreeFMUState"):
            state = P(pick)
            status = self.call(inst.fmu, name, I, [P, P], handle, C.byref(state))
            if status <= WARNING and handle == inst.handle and pick in inst.saved:
                del inst.saved[pick]
                self.stale_states[inst.fmu].append(pick)
            return status, bad and pick is not None, []
        if what in ("SerializedFMUstateSize", "SerializedFMUStateSize"):
            size = SZ()
            null = rng.random() < 0.05
            status = self.call(inst.fmu, name, I, [P, P, P], handle, pick,
                               None if null else C.byref(size))
            return status, bad or null, []
        if what in ("SerializeFMUstate", "SerializeFMUState"):
            size = SZ()
            if pick in inst.saved:
                self.call(inst.fmu, "fmi2SerializedFMUstateSize" if v == 2 else
                          "fmi3SerializedFMUStateSize", I, [P, P, P], inst.handle, pick,
                          C.byref(size))
            n, short = size.value, rng.random() < 0.1
            buffer, null = self.array(C.c_char, n)
            status = self.call(inst.fmu, name, I, [P, P, P, SZ], handle, pick, addr(buffer),
                               n - 1 if short and n else n)
            if status <= WARNING and not bad:
                self.serialized[buffer.raw[:n]] = inst.saved[pick]
            return status, bad or null or (short and n > 0), []
        # deserialize: bytes this fuzzer serialized, or (wrong on purpose) mutated ones
        known = list(self.serialized)
        data = rng.choice(known) if known else b"not a state"
        bad = not known
        if known and rng.random() < 0.2:
            k = rng.randrange(len(data))
            data, bad = data[:k] + bytes([data[k] ^ 0x41]) + data[k + 1:], True
        null = rng.random() < 0.05
        state = P()
        status = self.call(inst.fmu, name, I, [P, C.c_char_p, SZ, P], handle,
                           None if null else data, len(data), C.byref(state))
        if status <= WARNING and handle == inst.handle:
            meta = self.serialized.get(data)
            if meta is None:  # a mutation accepted: a state of unknown place
                meta = (True, None, inst.start)
            inst.saved[state.value] = meta
        return status, null, []

    def c_directional(self, inst, name, handle):
        rng, fmu = self.rng, inst.fmu
        nu, nk = rng.choice((0, 1, 2)), rng.choice((0, 1, 2))
        unknown = [rng.choice(fmu.unknowns) for _ in range(nu)]
        known = [rng.choice(fmu.knowns) for _ in range(nk)]
        bad = False
        if rng.random() < 0.1 and nu:
            unknown[0], bad = rng.choice(fmu.inputs + [fmu.n_vars, 0xFFFFFFFF]), True
        u_array, b1 = self.array(U32, nu, unknown)
        k_array, b2 = self.array(U32, nk, known)
        seed, b3 = self.array(D, nk, [1.0] * nk)
        out, b4 = self.array(D, nu)
        bad = bad or b1 or b2 or b3 or b4
        if inst.version == 2:
            status = self.call(fmu, name, I, [P, P, SZ, P, SZ, P, P], handle, addr(u_array), nu,
                               addr(k_array), nk, addr(seed), addr(out))
        else:
            n_seed, w1 = self.counted(nk)
            n_out, w2 = self.counted(nu)
            bad = bad or w1 or w2
            status = self.call(fmu, name, I, [P, P, SZ, P, SZ, P, SZ, P, SZ], handle,
                               addr(u_array), nu, addr(k_array), nk, addr(seed), n_seed,
                               addr(out), n_out)
        return status, bad, [out[i] for i in range(nu)] if status <= WARNING else []

    def c_step(self, inst, name, handle):
        rng = self.rng
        h = rng.choice((1e-3, 1e-3, 2e-3, 5e-4, 0.0, -1e-3, math.nan, math.inf))
        t = inst.time if inst.time is not None else 0.0
        wrong_time = rng.random() < 0.05
        if wrong_time:
            t += 1.0
        bad = not (h >= 0 and math.isfinite(h)) or (wrong_time and h > 0)
        if inst.version == 2:
            status = self.call(inst.fmu, name, I, [P, D, D, I], handle, t, h, 1)
            values = []
        else:
            results = [B(), B(), B(), D()]
            null = rng.random() < 0.05
            refs = [None if null and k == 1 else C.byref(r) for k, r in enumerate(results)]
            status = self.call(inst.fmu, name, I, [P, D, D, B, P, P, P, P], handle, t, h, True,
                               *refs)
            bad = bad or null
            values = [results[3].value] if status <= WARNING and not null else []
            if values and h > 0 and values[0] != t + h:
                raise Violation(f"fmi3DoStep: lastSuccessfulTime {values[0]!r}, not {t + h!r}")
        if handle == inst.handle:
            if status <= WARNING and h > 0:
                inst.time = t + h
            elif status == DISCARD and inst.version == 2:
                inst.state = "stepFailed"
        return status, bad, values

    def c_status(self, inst, name, handle):
        value = D()
        if name == "fmi2GetRealStatus":
            status = self.call(inst.fmu, name, I, [P, I, P], handle, 2, C.byref(value))
            if status <= WARNING and inst.time is not None and value.value != inst.time:
                raise Violation(f"fmi2GetRealStatus: {value.value!r}, not {inst.time!r}")
            return status, False, [value.value] if status <= WARNING else []
        flag = I()
        status = self.call(inst.fmu, name, I, [P, I, P], handle, 3, C.byref(flag))
        return status, False, []

    def c_me_states(self, inst, name, handle):
        """SetContinuousStates, Get(Continuous)States/Derivatives/Nominals/EventIndicators."""
        rng, nx = self.rng, inst.fmu.nx
        events = "EventIndicators" in name
        n = 0 if events else nx
        count, bad = self.counted(n)
        if name.endswith("SetContinuousStates"):
            x = [rng.uniform(-1.0, 1.0) for _ in range(nx)]
            if rng.random() < 0.1:
                x[rng.randrange(nx)], bad = math.nan, True
            buffer, null = self.array(D, nx, x)
        else:
            buffer, null = self.array(D, nx)
        status = self.call(inst.fmu, name, I, [P, P, SZ], handle, addr(buffer), count)
        bad = bad or (null and count > 0)
        values = [buffer[i] for i in range(count)] if status <= WARNING and buffer and \
            not name.endswith("SetContinuousStates") else []
        return status, bad, values

    def c_time(self, inst, name, handle):
        t = self.rng.choice((0.0, 0.01, 1.0, math.nan, math.inf))
        status = self.call(inst.fmu, name, I, [P, D], handle, t)
        if status <= WARNING and handle == inst.handle:
            inst.time = t
        return status, not math.isfinite(t), []

    def c_completed(self, inst, name, handle):
        flags = [B() if inst.version == 3 else I() for _ in range(2)]
        null = self.rng.random() < 0.05
        status = self.call(inst.fmu, name, I, [P, B if inst.version == 3 else I, P, P], handle,
                           1, None if null else C.byref(flags[0]), C.byref(flags[1]))
        return status, null, []

    def c_discrete(self, inst, name, handle):
        if inst.version == 2:
            info = (C.c_byte * 64)()
            null = self.rng.random() < 0.05
            status = self.call(inst.fmu, name, I, [P, P], handle, None if null else addr(info))
            return status, null, []
        flags = [B() for _ in range(5)] + [D()]
        null = self.rng.random() < 0.05
        refs = [None if null and k == 2 else C.byref(f) for k, f in enumerate(flags)]
        status = self.call(inst.fmu, name, I, [P] * 7, handle, *refs)
        return status, null or inst.interface == "cs", []

    def c_count(self, inst, name, handle):
        n = SZ()
        null = self.rng.random() < 0.05
        status = self.call(inst.fmu, name, I, [P, P], handle, None if null else C.byref(n))
        if status <= WARNING and name.endswith("ContinuousStates") and n.value != inst.fmu.nx:
            raise Violation(f"{name}: {n.value}, not {inst.fmu.nx}")
        return status, null, []

    def c_dependencies(self, inst, name, handle):
        rng, fmu = self.rng, inst.fmu
        vr = rng.choice(fmu.unknowns + [fmu.n_vars, 0xFFFFFFFF] + fmu.inputs)
        bad = vr not in fmu.unknowns
        n = SZ()
        status = self.call(fmu, "fmi3GetNumberOfVariableDependencies", I, [P, U32, P], handle,
                           vr, C.byref(n))
        if status > WARNING:
            return status, bad, []
        count, wrong = self.counted(n.value)
        arrays = [self.array(t, n.value) for t in (SZ, U32, SZ, I)]
        null = any(a is None for a, _ in arrays) and count > 0
        status = self.call(fmu, name, I, [P, U32, P, P, P, P, SZ], handle, vr,
                           *[addr(a) for a, _ in arrays], count)
        return status, bad or wrong or null, []

    def c_logging(self, inst, name, handle):
        rng = self.rng
        names = rng.choice(([], [b"logAll"], [b"logStatusError", b"logStatusWarning"],
                            [b"noSuchCategory"], [None]))
        bad = names in ([b"noSuchCategory"], [None])
        array = (C.c_char_p * max(1, len(names)))(*names)
        null = rng.random() < 0.05 and names
        status = self.call(inst.fmu, name, I, [P, I if inst.version == 2 else B, SZ, P], handle,
                           1, len(names), None if null else addr(array))
        return status, bad or bool(null), []

    def c_refused(self, inst, name, handle):
        """A function of what the FMU does not provide: refused whatever the arguments."""
        args = [self.rng.choice((None, addr((D * 8)()), 0)) for _ in range(8)]
        status = self.call(inst.fmu, name, I, [P] + [P] * 8, handle, *args)
        return status, True, []


def _calls():
    common = [("SetDebugLogging", "logging"), ("EnterInitializationMode", "plain"),
              ("ExitInitializationMode", "plain"), ("Terminate", "plain"), ("Reset", "plain"),
              ("EnterContinuousTimeMode", "plain"), ("EnterEventMode", "plain"),
              ("CompletedIntegratorStep", "completed"), ("SetTime", "time"),
              ("SetContinuousStates", "me_states"), ("GetContinuousStates", "me_states"),
              ("GetNominalsOfContinuousStates", "me_states"),
              ("GetEventIndicators", "me_states"), ("GetDirectionalDerivative", "directional"),
              ("DoStep", "step")]
    v2 = [("fmi2" + n, f) for n, f in common] + [
        ("fmi2SetupExperiment", "setup"), ("fmi2GetDerivatives", "me_states"),
        ("fmi2NewDiscreteStates", "discrete"), ("fmi2GetRealStatus", "status"),
        ("fmi2GetBooleanStatus", "status"), ("fmi2CancelStep", "plain"),
        ("fmi2SetRealInputDerivatives", "refused"), ("fmi2GetRealOutputDerivatives", "refused"),
        ("fmi2GetIntegerStatus", "refused"), ("fmi2GetStringStatus", "refused")] + [
        (f"fmi2{a}{t}", "values") for a in ("Get", "Set")
        for t in ("Real", "Real", "Real", "Integer", "Boolean", "String")] + [
        (f"fmi2{n}FMUstate", "state") for n in ("Get", "Get", "Set", "Set", "Free", "Serialize",
                                                "DeSerialize")] + [
        ("fmi2SerializedFMUstateSize", "state")]
    v3 = [("fmi3" + n, f) for n, f in common] + [
        ("fmi3EnterInitializationMode", "setup"),
        ("fmi3GetContinuousStateDerivatives", "me_states"),
        ("fmi3UpdateDiscreteStates", "discrete"), ("fmi3GetNumberOfContinuousStates", "count"),
        ("fmi3GetNumberOfEventIndicators", "count"), ("fmi3GetVariableDependencies", "dependencies"),
        ("fmi3EnterStepMode", "plain"), ("fmi3EnterConfigurationMode", "plain"),
        ("fmi3ExitConfigurationMode", "plain"), ("fmi3EvaluateDiscreteStates", "plain"),
        ("fmi3GetAdjointDerivative", "refused"), ("fmi3GetOutputDerivatives", "refused"),
        ("fmi3GetIntervalDecimal", "refused"), ("fmi3SetShiftDecimal", "refused"),
        ("fmi3ActivateModelPartition", "refused")] + [
        (f"fmi3{a}{t}", "values") for a in ("Get", "Set")
        for t in TYPES3 + ["Float64", "Float64", "Float64"]] + [
        (f"fmi3{n}FMUState", "state") for n in ("Get", "Get", "Set", "Set", "Free", "Serialize",
                                                "Deserialize")] + [
        ("fmi3SerializedFMUStateSize", "state")]
    return {2: v2, 3: v3}


CALLS = _calls()
# how often a function is drawn against the others (1): the calls that move a run on more
WEIGHT = {"DoStep": 8.0, "EnterInitializationMode": 3.0, "ExitInitializationMode": 3.0,
          "SetupExperiment": 2.0, "EnterContinuousTimeMode": 3.0, "SetTime": 2.0,
          "SetContinuousStates": 2.0, "GetDerivatives": 2.0,
          "GetContinuousStateDerivatives": 2.0, "CompletedIntegratorStep": 2.0,
          "Reset": 0.3, "Terminate": 0.5}

class Arr:
    """An array argument of a sweep row: a buffer of n values of ctype (initial ``values``)."""

    def __init__(self, ctype, n, values=()):
        self.buffer = (ctype * max(n, 1))(*values)


def _rows(fmu, v):
    """(function, arguments) of every function with array arguments, the arrays Arr."""
    p, nv = f"fmi{v}", [] if v == 2 else [2]
    outs, ins = fmu.kinds[("Real", "output")][:2], fmu.inputs[:2]
    ints, strs = fmu.kinds[("Integer", "parameter")][:2], fmu.kinds[("String", "parameter")][:2]
    real, integer = ("Real", "Integer") if v == 2 else ("Float64", "Int32")
    boolean = I if v == 2 else B
    nx = fmu.nx
    rows = [(f"{p}Get{real}", [Arr(U32, 2, outs), 2, Arr(D, 2)] + nv),
            (f"{p}Set{real}", [Arr(U32, 2, ins), 2, Arr(D, 2)] + nv),
            (f"{p}Get{integer}", [Arr(U32, 2, ints), 2, Arr(I, 2)] + nv),
            (f"{p}Set{integer}", [Arr(U32, 2, ints), 2,
                                  Arr(I, 2, [int(fmu.start[r]) for r in ints])] + nv),
            (f"{p}GetString", [Arr(U32, 2, strs), 2, Arr(C.c_char_p, 2)] + nv),
            (f"{p}SetString", [Arr(U32, 2, strs), 2,
                               Arr(C.c_char_p, 2, [fmu.start[r].encode() for r in strs])] + nv),
            (f"{p}GetBoolean", [Arr(U32, 2, outs), 2, Arr(boolean, 2)] + nv),
            (f"{p}SetBoolean", [Arr(U32, 2, outs), 2, Arr(boolean, 2)] + nv),
            (f"{p}GetDirectionalDerivative",
             [Arr(U32, 2, fmu.unknowns[:2]), 2, Arr(U32, 2, fmu.knowns[:2]), 2]
             + ([Arr(D, 2, [1.0, 1.0]), Arr(D, 2)] if v == 2 else
                [Arr(D, 2, [1.0, 1.0]), 2, Arr(D, 2), 2])),
            (f"{p}SetContinuousStates", [Arr(D, nx), nx]),
            (f"{p}GetDerivatives" if v == 2 else f"{p}GetContinuousStateDerivatives",
             [Arr(D, nx), nx]),
            (f"{p}GetContinuousStates", [Arr(D, nx), nx]),
            (f"{p}GetNominalsOfContinuousStates", [Arr(D, nx), nx])]
    if v == 3:
        rows += [("fmi3GetFloat64", [Arr(U32, 1, outs[:1]), 1, Arr(D, 1), 1]),
                 ("fmi3GetFloat32", [Arr(U32, 2, outs), 2, Arr(C.c_float, 2), 2]),
                 ("fmi3SetUInt64", [Arr(U32, 2, outs), 2, Arr(C.c_uint64, 2), 2]),
                 ("fmi3GetBinary", [Arr(U32, 2, outs), 2, Arr(SZ, 2), Arr(P, 2), 2]),
                 ("fmi3GetClock", [Arr(U32, 2, outs), 2, Arr(B, 2)])]
    return rows


def _prepared(fuzz, fmu, v, interface, running):
    """A live instance in initialization mode, or (``running``) in step mode, or in
    continuous-time mode (Model Exchange)."""
    fuzz.instantiate_as(fmu, v, interface, name=b"nulls")
    inst = fuzz.live[-1]
    for name in ([f"fmi{v}EnterInitializationMode"] if v == 3 else
                 ["fmi2SetupExperiment", "fmi2EnterInitializationMode"]):
        if name.endswith(("SetupExperiment", "EnterInitializationMode")) and \
                (v == 3 or name.endswith("SetupExperiment")):
            argtypes = [P, I, D, D, I, D] if v == 2 else [P, B, D, D, B, D]
            assert fuzz.call(fmu, name, I, argtypes, inst.handle, 0, 0.0, 0.0, 0, 0.0) == OK
        else:
            assert fuzz.call(fmu, name, I, [P], inst.handle) == OK
    inst.state = "initializationMode"
    if running:
        assert fuzz.call(fmu, f"fmi{v}ExitInitializationMode", I, [P], inst.handle) == OK
        inst.state = inst.running
        if interface == "me":
            assert fuzz.call(fmu, f"fmi{v}EnterContinuousTimeMode", I, [P], inst.handle) == OK
            inst.state = "continuousTimeMode"
    return inst


def sweep_null_arrays(fuzz):
    """Every array argument of every function of both versions, NULL where its count is
    not zero, the others right, on the first instance whose state allows the call: refused,
    with a message that says which array is NULL. The number of calls made."""
    made = 0
    for v, fmu in fuzz.fmus.items():
        instances = [_prepared(fuzz, fmu, v, i, r) for r in (True, False) for i in ("cs", "me")]
        for name, args in _rows(fmu, v):
            for k, arg in enumerate(args):
                if not isinstance(arg, Arr):
                    continue
                values = [None if j == k else C.addressof(a.buffer) if isinstance(a, Arr)
                          else a for j, a in enumerate(args)]
                for inst in instances:
                    status = fuzz.call(fmu, name, I, [P] * (len(values) + 1), inst.handle,
                                       *values)
                    said = fuzz.messages[-1][1] if fuzz.messages else ""
                    if "not allowed in state" not in said and "is a function of" not in said:
                        break
                made += 1
                if status != ERROR or "NULL" not in said:
                    raise Violation(f"{name} with argument {k + 2} NULL returned {status}: "
                                    f"{said!r}")
    return made


def main(argv):
    fmu2, fmu3, seed = Fmu(argv[1]), Fmu(argv[2]), argv[3]
    faulthandler.enable()
    fuzz = Fuzzer(random.Random(seed), fmu2, fmu3)
    try:
        if seed == "nulls":
            print(json.dumps({"null_calls": sweep_null_arrays(fuzz)}))
            return 0
        for _ in range(int(argv[4])):
            fuzz.one()
    except Violation as exc:
        print(json.dumps({"violation": str(exc), "seed": seed, "calls": list(fuzz.history),
                          "messages": fuzz.messages}))
        return 1
    print(json.dumps({"seed": seed, "calls": sum(v for k, v in fuzz.counts.items()
                                                 if k.startswith("fmi")),
                      "counts": dict(fuzz.counts)}))
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv))
