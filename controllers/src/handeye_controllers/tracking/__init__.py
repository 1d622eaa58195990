"""Visual tracking of a manoeuvring target (Adaptable Motion Behaviour, seed 002).

:mod:`.singer` — the Singer manoeuvring-target model (eqs. 1-3) in a Kalman filter built on
filterpy, the constant-velocity baseline, and prediction over the reaction time.
"""
