"""The kick environment: the scene, the demonstration it imitates, the env (`kick`: reset and step, every
semantic of the task), its rewards, observations, actions and pushes, and the physics it steps (`physics`:
MJX or MuJoCo C worlds behind one narrow service)."""
