"""The plants a loop runs a controller on: the analytic model (`analytic`) and the MuJoCo twin
(`mujoco`). A plant never imports a controller."""
