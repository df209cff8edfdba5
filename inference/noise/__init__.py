"""The Gaussian-process modelling error of Eq. 9 of seed 000: kernels (written once), the
sampler of its paths, and the statistics that calibrate it on a series."""
