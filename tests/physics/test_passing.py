"""The model's and the work arrays passed by reference (model/physics/compiled.py,
Passing): their numba type, and a compiled entry point handed something that is not what
its signature was chosen for, which must raise a TypeError that says so, never read
memory that is not an array."""
import numpy as np
import pytest

import model
from support.models import load
from model.physics.compiled import Reference, argument_type, entry_point
from model.physics.kernels import evaluate


@pytest.fixture(scope="module")
def bound():
    m = load("two_link")
    sim = model.Simulation(m)
    args = (m.arrays, sim.work, 0.0, sim.state[m.slice_q].copy(), sim.state[m.slice_v].copy(),
            sim.u, sim.state[m.slice_phi].copy(), False)
    return entry_point(evaluate, *args), args


def test_the_arrays_are_typed_as_references_to_their_tuples():
    m = load("two_link")
    typ = argument_type(m.arrays)
    assert isinstance(typ, Reference)
    assert typ.tuple_type.fields == m.arrays._fields


def test_an_entry_point_refuses_a_tuple_of_another_size(bound):
    entry, (A, W, *rest) = bound
    with pytest.raises(TypeError, match="not a Work: a tuple of another size"):
        entry(A, tuple(W)[:-1], *rest)


def test_an_entry_point_refuses_a_field_that_is_not_an_array(bound):
    entry, (A, W, *rest) = bound
    with pytest.raises(TypeError, match="a field of this Arrays is not an array"):
        entry(A._replace(node_mass=None), W, *rest)


def test_after_a_refusal_the_same_entry_point_evaluates_as_before(bound):
    entry, args = bound
    first = entry(*args)
    with pytest.raises(TypeError):
        entry(args[0]._replace(chol=[1.0]), *args[1:])
    again = entry(*args)
    assert first == again and np.all(np.isfinite(args[1].acc))
