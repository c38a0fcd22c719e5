"""The control loops: PID, the loop plants the tuned PIDs close, the model-based baseline,
the discretised loop the simulator steps, and the analysis of that sampled loop."""
