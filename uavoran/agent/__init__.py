"""The learner: Dueling Double DQN with n-step returns over the batched environment, its
config, evaluations against the exact planner, and transfer from a parent model."""
