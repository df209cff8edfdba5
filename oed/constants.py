"""Physical constants shared by the designer and the inference engine.

Earth's gravitational parameter and reference radius are JGM-3's (the values brahe's
bundled ``GravityModelType.JGM3`` model carries), so the linear model of seed 001 and the
full dynamics of seed 000 use one Earth.
"""

GM_EARTH_M3_S2 = 3.986004415e14
R_EARTH_M = 6378136.3
OMEGA_EARTH_RAD_S = 7.292115146706979e-5
UM_S2 = 1e-6  # one micrometre per second squared, in m/s^2
