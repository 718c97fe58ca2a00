"""Carrying a plan out on a robot: the executor (Algorithm 1, closed loop), the robot as the
macros see it (``proxy``), detours through free space (``detour`` plans them, ``detouring``
drives them), what the robot's sensors said along the way (``observation``) and how each
segment went (``outcome``)."""
