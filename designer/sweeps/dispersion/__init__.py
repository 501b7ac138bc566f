"""Dispersion campaigns and robust design (docs/dispersion.md): a result as the Monte Carlo
flight's plans, the seeded chunks and their statistics, the robust wrapper."""
