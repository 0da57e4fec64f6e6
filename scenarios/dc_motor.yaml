# DC motor ladder. Scenario I and the targets are the paper's (Appendix C, Case I);
# II and III follow the paper's ladder shape (noise + disturbance, then parameters).
# Disturbance: disturbance_level * sin(2 pi f t) added to the voltage before the +-24 V clip.
plant: dc_motor
scenarios:
  - id: I
    description: nominal, theta0 = pi, no noise, no disturbance
    initial_condition_range: [3.141592653589793, 3.141592653589793]
    randomness_level: 0.0
    disturbance_level: 0.0
    param_uncertainty: 0.0
    horizon: 10.0
    dt: 0.01
    solver: euler
    targets: {mse: 0.9, settling_time: 3.0, overshoot: 10.0}
    max_iterations: 30
    min_iterations: 6
  - id: II
    description: measurement noise and a sinusoidal actuator disturbance
    initial_condition_range: [3.141592653589793, 3.141592653589793]
    randomness_level: 0.01
    disturbance_level: 1.0
    disturbance_model: sine
    disturbance_frequency_hz: 5.0
    param_uncertainty: 0.0
    horizon: 10.0
    dt: 0.01
    targets: {mse: 0.9, settling_time: 3.0, overshoot: 10.0}
    max_iterations: 30
    min_iterations: 6
  - id: III
    description: +-20 % uncertainty on K, R, L, J, b
    initial_condition_range: [3.141592653589793, 3.141592653589793]
    param_uncertainty: 0.2
    horizon: 10.0
    dt: 0.01
    targets: {mse: 0.9, settling_time: 3.0, overshoot: 10.0}
    max_iterations: 30
    min_iterations: 6
