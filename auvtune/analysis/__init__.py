"""Analysis of the model and of tuned gains: stability, stress, robustness, nonlinear
validation and the paper's claims."""
