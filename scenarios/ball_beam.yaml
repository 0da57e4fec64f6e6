# Ball and beam ladder: the paper's Scenarist answers (Appendix C, Case II) and targets.
# Disturbance: disturbance_level * sin(2 pi 5 Hz t) added to the command before the +-5 clip
# (this model reproduces Table 2; a Gaussian disturbance does not).
plant: ball_beam
scenarios:
  - id: I
    description: nominal, r0 = 1
    initial_condition_range: [1.0, 1.0]
    randomness_level: 0.0
    disturbance_level: 0.0
    param_uncertainty: 0.0
    horizon: 20.0
    dt: 0.01
    targets: {mse: 0.2, settling_time: 6.0, overshoot: 5.0}
    max_iterations: 20
    min_iterations: 5
  - id: II
    description: measurement noise 0.01 and a 5 Hz actuator disturbance of amplitude 1
    initial_condition_range: [1.0, 1.0]
    randomness_level: 0.01
    disturbance_level: 1.0
    disturbance_model: sine
    disturbance_frequency_hz: 5.0
    param_uncertainty: 0.0
    horizon: 20.0
    dt: 0.01
    targets: {mse: 0.2, settling_time: 6.0, overshoot: 5.0}
    max_iterations: 20
    min_iterations: 5
  - id: III
    description: +-20 % uncertainty on the ball's m, R and J
    initial_condition_range: [1.0, 1.0]
    randomness_level: 0.0
    disturbance_level: 0.0
    param_uncertainty: 0.2
    horizon: 20.0
    dt: 0.01
    targets: {mse: 0.2, settling_time: 6.0, overshoot: 5.0}
    max_iterations: 20
    min_iterations: 5
