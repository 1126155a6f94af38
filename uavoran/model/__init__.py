"""What inference needs and nothing more: a network's spec, the network built from it, model
files (safetensors with the spec beside the weights), the greedy policy and the shipped
generalist. It loads torch, never the simulator (no Gymnasium, numba, SciPy or planner), so a
service that only serves a network (the xApp) starts on this alone."""
