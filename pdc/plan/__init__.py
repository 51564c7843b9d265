"""Planning in the simulator: receding-horizon sampling over the oracle's action space, with the
CPU simulator as its model, and the demonstrations it plans (docs/plan.md)."""
