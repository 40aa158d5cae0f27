"""The batched environment on RL libraries' own terms, one module per library, each needing its
optional extra (``pip install 'cable_mj[sb3]'``, ``[torchrl]``, ``[benchmarl]``): :mod:`.sb3` (a
Stable-Baselines3 ``VecEnv``), :mod:`.torchrl` (a batched TorchRL ``EnvBase``, agents in TorchRL's
layout), :mod:`.benchmarl` (a BenchMARL task on it)."""
