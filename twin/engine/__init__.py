"""What runs a controller on a plant: the one loop (`loop`: `run_loop` drives the backend the
plant chooses), the compiled laws and their whole runs on the analytic plants
(`closed_loop`), the guarded controller (`guard`), the stop signals (`stop`), the blocks it
hands its sinks (`blocks`), a run's budget (`budget`) and the kernels' warm-up (`warm`)."""
