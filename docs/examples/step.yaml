# One set-point step for any plant (no plant: line): the plant at rest, the reference
# stepped from 0 to 1 at t = 0, with measurement noise.
scenarios:
  - id: I
    description: a unit set-point step from rest, with measurement noise
    reference: 1.0
    initial_condition_range: [0.0, 0.0]
    randomness_level: 0.01
    horizon: 40.0
    dt: 0.01
    targets: "settling_time <= 20, overshoot <= 10"
