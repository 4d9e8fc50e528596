"""The analysis wing: what is computed about a model besides a run.

- linear.py: linear models at an operating point (``model.linearize``), modes, Bode;
- exchange.py: Model Exchange (derivatives and outputs at a master's states);
- states.py: the names of the continuous states.
"""
