"""Khan & Chen natural oscillation and optimal sinusoidal gaits (see docs/khan_chen.md)."""
