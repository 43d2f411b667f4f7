"""Many runs: sweeps (`sweep`), the traction rig (`traction`) and the studies (`studies`)."""
