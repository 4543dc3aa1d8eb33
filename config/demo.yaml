# make demo's configuration: tools/demo/run, and the README's session of make demo's drive
# (section Reports). Everything else is magheadd's default (config/magheadd.yaml says each).
geomagnetic:
  decimal_year: 2026.0        # the simulator's date, for the declination from WMM2025
estimator:
  heading_decimation: 10      # one heading in 10 samples (10 Hz from the emulator): what the monitor and the report need
calibration:
  file: calibration.yaml      # in the folder magheadd runs in (tools/demo/run names its own with --calibration-file)
lcm:
  publish_raw: true           # the device's bytes on MAGHEAD_RAW, so that maghead-replay replays them exactly
