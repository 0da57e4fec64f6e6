# Double inverted pendulum. The paper's Table 4 scenario is not recoverable; this ladder is
# our choice (output theta1, start theta1 in [0.05, 0.15] rad with theta2 = 0.1 rad; the
# overshoot target of 20 % is the paper's).
plant: double_pendulum
scenarios:
  - id: I
    description: nominal, theta1 = theta2 = 0.1 rad
    initial_condition_range: [0.1, 0.1]
    horizon: 10.0
    dt: 0.01
    targets: {mse: 0.005, settling_time: 5.0, overshoot: 20.0}
    max_iterations: 150
    min_iterations: 10
  - id: II
    description: measurement noise 0.001 rad and a 5 Hz torque disturbance of 0.05 N m
    initial_condition_range: [0.1, 0.1]
    randomness_level: 0.001
    disturbance_level: 0.05
    disturbance_model: sine
    horizon: 10.0
    dt: 0.01
    targets: {mse: 0.005, settling_time: 5.0, overshoot: 20.0}
    max_iterations: 150
    min_iterations: 10
  - id: III
    description: +-10 % on masses and lengths, theta1 spread over [0.05, 0.15] rad
    initial_condition_range: [0.05, 0.15]
    param_uncertainty: 0.1
    horizon: 10.0
    dt: 0.01
    targets: {mse: 0.005, settling_time: 5.0, overshoot: 20.0}
    max_iterations: 150
    min_iterations: 10
