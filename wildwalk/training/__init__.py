"""Single-machine training: the inline runner (actors + learner in one process), checkpoints, metrics and
TensorBoard logging, the progress display, and evaluation summaries."""
