"""The foundation of autoski, below every layer (DESIGN.md section 2): what the simulator and the autonomy layers
must agree on and nothing else.

- ``schema``: the strict config loader (frozen dataclass sections, ranges, YAML) and the atomic file helpers;
- ``records``: the physical records several layers read (robot, ski, snow, air, camera, gate geometry);
- ``physics``: gravity, Howe's carving radius (paper eq. 2), the snow's penetration depth, box inertias.

It imports no layer (sim, perception, planning, control) and no application module; importing this package
imports none of its modules.
"""
