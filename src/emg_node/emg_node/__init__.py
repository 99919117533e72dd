"""High-density EMG decoder with multilayer non-negative matrix factorisation synergies (seed
001, chapter 6): streaming preprocessing, calibration and proportional 2-DoF velocity.
"""
