"""The scene wing: what a user writes, read and checked, with no compiler and no numpy
arrays of the model (``import model.scene`` stays cheap).

- schema.py: every key a scene file may hold (types, units, ranges, defaults);
- reader.py: TOML -> a validated :class:`Scene` (``load_scene``, ``scene_from_dict``);
- parameters.py: the names users set (``--set``, FMU start values, sweeps);
- limits.py: the sizes and magnitudes the assembly and float64 can carry;
- errors.py: :class:`SceneError` and how values appear in messages;
- inputs.py, signal_csv.py: input signals from a CSV file (one reader for every program);
- profiles.py: prescribed hub motions.
"""
