"""Brax PPO training of the kick policy (`train`) and what it drives: the networks, the training wrappers,
the changes to brax while it runs, checkpoints, the metrics log, and the policy file export."""
