"""The toolkit around the training core: CLI, run records, evaluation, sweeps, reports' inputs.
(MuJoCo's rendering backend is chosen in trainers/__init__.py, before mujoco is first imported.)"""
