format: magheadd-calibration-1
devices:
  037003F8:
    created_utc: 2026-12-13001, 0.002]
    accel_bias: [0.01, 028, 0.52]
    hard_iron_std: [0.001, 0.001, 0.002]
    accel_bias: [0.01, 0.02, -0.03]
    gyro_bias: [0.001, -0.002, 0.003]
    field_intensity: 1.11
    field_inclination_deg: 63.6
