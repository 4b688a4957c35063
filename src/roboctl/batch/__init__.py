"""Many robots at once, on CPU threads or a GPU: N perturbed copies of one robot simulated
together, control laws evaluated for all of them in one call, and learning environments over
them.

- ``roboctl.batch.plant``: :class:`BatchedMujocoPlant` (MuJoCo's ``rollout`` thread pool)
  and :class:`WorldPerturbation` (payload, mass scale, friction, delay, sensor noise).
- ``roboctl.batch.laws``: PD + gravity, computed torque, sliding mode, H∞, joint impedance and
  policy laws for ``(N, n)`` states, on Pinocchio (:class:`ModelDynamics`) or the simulator's
  own terms (:class:`SimulatorDynamics`).
- ``roboctl.batch.estimators``, ``roboctl.batch.safety``, ``roboctl.batch.recorder``: the
  Kalman velocity estimator, the safety layer's limiter and the run log for every world, as
  ``sweep --backend batch`` uses them (``roboctl.experiments.sweep_batch``).
- ``roboctl.batch.vector_env``: :class:`BatchedManipulatorEnv`, a Gymnasium ``VectorEnv``.
- ``roboctl.batch.sb3``: the same as a stable-baselines3 ``VecEnv`` (the ``rl`` extra).
- ``roboctl.batch.warp_plant``: :class:`BatchedWarpPlant`, the same batch on MuJoCo Warp
  (the ``gpu`` extra): on a CUDA device, arrays staying there (torch views without copies);
  on Warp's CPU device for checks on machines without one.
- ``roboctl.batch.warp_laws``: PD + gravity, computed torque, joint impedance and policy laws
  as Warp kernels on the Warp plant's device and its worlds' own terms (a closed loop that
  never leaves the GPU).
- ``roboctl.batch.torch_env``, ``roboctl.batch.skrl_env``: the batched environment on the Warp
  plant with torch tensors in and out, and skrl's environment interface over it (PPO for
  ``train --backend gpu``).

Nothing is imported here (MuJoCo, Pinocchio, Gymnasium and torch load with the submodule that
needs them).
"""
