# The scenarios of spring:SPRING: each a Monte Carlo, each with its own targets.
plant: spring_cart
scenarios:
  - id: I
    description: released at 0.5 m, nominal
    initial_condition_range: [0.5, 0.5]
    targets: "settling_time <= 2, overshoot <= 5"
  - id: II
    description: measurement noise and +-20 % on every parameter
    initial_condition_range: [0.5, 0.5]
    randomness_level: 0.005
    param_uncertainty: 0.2
    targets: "settling_time <= 2, overshoot <= 5"
