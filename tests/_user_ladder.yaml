# A ladder for plants.examples.hanging:HANGING, in the shipped format; its targets are bounds.
plant: hanging_pendulum
scenarios:
  - id: I
    description: released at 1 rad, nominal
    initial_condition_range: [1.0, 1.0]
    targets: "settling_time <= 2.5, overshoot <= 15"
    max_iterations: 6
    min_iterations: 2
  - id: II
    description: measurement noise
    initial_condition_range: [1.0, 1.0]
    randomness_level: 0.005
    targets: ["settling_time <= 2.5", "overshoot <= 15"]
    max_iterations: 6
    min_iterations: 2
