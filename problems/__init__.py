"""The problem library: the seed paper's quadrotor and benchmark problems with known optima."""
