"""Full-dynamics thrust inference (seed 000): CasADi orbital dynamics with truncated
spherical-harmonic gravity, drag, thrust and Gaussian-process modelling error inside an
ensemble Kalman update; brahe provides the independent high-fidelity truth."""

__version__ = "0.1.0"
