"""The physical model: the robot MJCF attached per agent (``robot``), the arena (``arena``), one
wrapper of MjModel/MjData (``physics``), the wheel layer (``wheel_layer``), the contact monitor
(``plausibility``), one definition of an episode (``episode/``) and its three users: the serial
kernel (``serial``), the batched kernel (``batch``) and the composer tasks (``tasks``).
"""
