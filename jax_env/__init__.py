"""DeepKick-RS Python side: the MJX kick environment (scene, reference, env, rewards, observations,
actions) and its Brax PPO training, evaluation and export. Submodules are imported explicitly
(`from jax_env.env import KickEnv`) so that importing the package pulls in no heavy dependency."""
