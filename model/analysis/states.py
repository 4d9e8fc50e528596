"""Names of the continuous states: what linear models (model.linearize) and a Model
Exchange FMU call the entries of the state vector (its layout: model.physics.layout).

The states are the generalized coordinates and their rates: the free nodes' positions
(in free-node order, x and y interleaved) and the elastic joints' motor angles, then
their velocities and rates, then the input work and the dissipated energy::

    <beam>.node<k>.x, <beam>.node<k>.y     position of node k of the beam (k = 0 at
                                           its start), m
    <joint>.motor.angle                    motor angle of elastic joint <joint>, rad
    <beam>.node<k>.vx, <beam>.node<k>.vy   its velocity, m/s
    <joint>.motor.rate                     the motor's rate, rad/s
    energy.input_work, energy.dissipated   J (the outputs of the same names)

The motor states and the energies are also outputs of the same names.

A node that joints share belongs to several beams; it is named after the first of
them in the scene's order.
"""


def node_names(model):
    """Per free node, ``<beam>.node<k>``."""
    nf = model.topology.n_free
    names = [None] * nf
    for beam, nodes in zip(model.beam_names, model.topology.beam_nodes):
        for k, i in enumerate(nodes):
            if i < nf and names[i] is None:
                names[i] = f"{beam}.node{k}"
    return names


def state_names(model, energies=True):
    """The names of the state vector's continuous entries (without the energies: the
    motion q, qdot alone, as linear models have it)."""
    nodes = node_names(model)
    motors = [model.joint_names[j] for j in model.arrays.e_joint]
    names = [f"{n}.{c}" for n in nodes for c in ("x", "y")] + [f"{m}.motor.angle" for m in motors]
    names += [f"{n}.{c}" for n in nodes for c in ("vx", "vy")]
    names += [f"{m}.motor.rate" for m in motors]
    if energies:
        names += ["energy.input_work", "energy.dissipated"]
    return names
