"""Controllers: pure objects mapping observations to commands. They never import mujoco."""
