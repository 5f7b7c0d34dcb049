"""The engines that run a scenario: the exact kinematic reference (``kinematic``) and the MuJoCo
robots (``mujoco/``: robot, arena, physics, wheel layer, plausibility, the episode plan and rules,
the serial and batched kernels, the composer tasks). They import ``spec`` and ``controllers``
only, never ``theory``: an engine produces trajectories and physical metrics, the theory judges
them.
"""
