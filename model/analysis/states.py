"""Names of the continuous states: what linear models (model.linearize) and a Model
Exchange FMU call the entries of the state vector (its layout: model.physics.layout).

The states are the free nodes' positions and velocities, in free-node order, x and y
interleaved, then the input work and the dissipated energy::

    <beam>.node<k>.x, <beam>.node<k>.y     position of node k of the beam (k = 0 at
                                           its start), m
    <beam>.node<k>.vx, <beam>.node<k>.vy   its velocity, m/s
    energy.input_work, energy.dissipated   J (the outputs of the same names)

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
    names = [f"{n}.{c}" for n in nodes for c in ("x", "y")]
    names += [f"{n}.{c}" for n in nodes for c in ("vx", "vy")]
    if energies:
        names += ["energy.input_work", "energy.dissipated"]
    return names
