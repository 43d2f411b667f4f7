"""What runs a controller on a plant: the loop (`loop`), its compiled paths (`fast_twin` for
the twin, `closed_loop` for the analytic plant and the compiled laws), the guarded controller
(`guard`), the stop signals (`stop`), the blocks it hands its sinks (`blocks`), a run's budget
(`budget`) and the kernels' warm-up (`warm`)."""
