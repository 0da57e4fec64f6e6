# Inverted pendulum ladder (paper: nominal, measurement noise, uncertainty + disturbance;
# targets MSE <= 0.25, Ts <= 2 s, overshoot <= 10 %, 4 iterations per cycle). The paper does
# not print the noise, disturbance and uncertainty levels: those below are our choice.
plant: inverted_pendulum
scenarios:
  - id: I
    description: nominal, theta0 = 120 degrees from upright
    initial_condition_range: [2.0943951023931953, 2.0943951023931953]
    horizon: 5.0
    dt: 0.01
    targets: {mse: 0.25, settling_time: 2.0, overshoot: 10.0}
    max_iterations: 4
    min_iterations: 2
  - id: II
    description: measurement noise 0.02 rad on both states
    initial_condition_range: [2.0943951023931953, 2.0943951023931953]
    randomness_level: 0.02
    horizon: 5.0
    dt: 0.01
    targets: {mse: 0.25, settling_time: 2.0, overshoot: 10.0}
    max_iterations: 4
    min_iterations: 2
  - id: III
    description: +-20 % on m, l, b and a 5 Hz torque disturbance of 0.2 N m
    initial_condition_range: [2.0943951023931953, 2.0943951023931953]
    disturbance_level: 0.2
    disturbance_model: sine
    disturbance_frequency_hz: 5.0
    param_uncertainty: 0.2
    horizon: 5.0
    dt: 0.01
    targets: {mse: 0.25, settling_time: 2.0, overshoot: 10.0}
    max_iterations: 4
    min_iterations: 2
