"""The policy runtime: the networks (``networks``), the ``liftpath-policy/1`` folder and the
bundled policies (``io``), the ``.npz`` container it and the checkpoints share (``checkpoint``),
and the ``liftpath-onnx/1`` export and its onnxruntime check (``onnx``).

``deterministic_action`` (``networks``) is the action every consumer runs. The learner writes
policies through this room and the planner's ``--method rl`` runs them through it; neither
imports the other.
"""
