"""What a run is, before anything runs: scenario files and their validation (``scenarios``,
``config``), the registries of laws, opponents, metrics and robots (``registry``, ``metrics``),
the user-error base (``errors``), file helpers (``files``), MJCF names and the robot's numbers
(``constants``), the trajectory record (``trajectory``) and STL properties (``stl``). Imports
only ``controllers``.
"""
