"""Physical constants: the only home of numbers that describe nature.

Components take planet constants as options whose defaults come from here, so a mission file can
override them (the Delta III benchmark uses its own mu and R_e).
"""
import math

# --- WGS 84 (NIMA TR8350.2, 3rd ed., tables 3.1-3.5) ---------------------------------------
WGS84_A = 6378137.0                  # m, semi-major axis (equatorial radius)
WGS84_F = 1.0 / 298.257223563        # flattening
WGS84_MU = 3.986004418e14            # m^3/s^2, GM including the atmosphere
WGS84_OMEGA = 7.292115e-5            # rad/s, nominal mean angular velocity
WGS84_J2 = 1.08262668e-3             # -, EGM96 C20 = -4.841653717e-4 (normalised): J2 = -sqrt(5) C20

# --- standard gravity and sea-level air (US Standard Atmosphere 1976) -------------------------
G0 = 9.80665                         # m/s^2
RHO_SL = 1.225                       # kg/m^3
P_SL = 101325.0                      # Pa
T_SL = 288.15                        # K
GAMMA_AIR = 1.4                      # -, ratio of specific heats
R_AIR = 287.05287                    # J/(kg K), specific gas constant of dry air
BOLTZMANN = 1.380649e-23             # J/K

# --- Sutton-Graves stagnation-point heating, Earth air (Sutton & Graves, NASA TR R-376, 1971) -
SUTTON_GRAVES_K = 1.7415e-4          # kg^0.5 / m, q = k sqrt(rho / R_n) V^3 in W/m^2

DEG = math.pi / 180.0
