# magheadd configuration. Every key is optional: what is left out keeps the default shown here.
# `magheadd --check-config -c FILE` validates a file and exits 0 when it is valid; an unknown key,
# a wrong type or a value out of range is named with its line, and magheadd exits with code 2
# before it opens anything.

device:
  # Where the MTi is. A serial port (/dev/ttyUSB0; opened with libserialport), tty:PATH or a pty
  # (/dev/pts/N; opened with termios), tcp://HOST:PORT (serial-to-Ethernet bridge),
  # file:CAPTURE (a raw Xbus capture), or lcm:CHANNEL (imu_sample_t messages, e.g. from
  # lcm-logplayer). `--device` overrides it.
  path: /dev/ttyUSB0
  baud: 115200              # bit/s, 8N1, no flow control (the MTi-G710's default is 115200)
  read_only: false          # true: never write to the device (receive-only wiring); it must already stream
  configure_output: true    # write the output configuration below to the device at start
  sample_rate_hz: 100       # inertial outputs, Hz: a divisor of 10000 (100, 200, 400, ...)
  mag_rate_hz: 100          # magnetic field, Hz (the MTi-G710 gives at most 100)
  precision: float32        # float32 | fp1220 | fp1632 | float64
  gnss_outputs: true        # also ask for the position (4 Hz), for the magnetic model; false for an MTi without GNSS
  silence_timeout_s: 1.0    # no frame for this long: the device is taken as gone and reopened
  reconnect_min_s: 0.25     # first wait before reopening, s; doubles after each failure ...
  reconnect_max_s: 8.0      # ... up to this, s
  setup_timeout_s: 0.5      # wait for each reply during setup, s
  setup_retries: 4          # tries per setup command

mounting:
  # R_bs: rotates sensor-frame vectors (the MTi's housing: x forward, y left, z up when flat) into
  # the vehicle body frame (x forward, y right, z down). This is an MTi lying flat, x forward.
  rotation_body_from_sensor: [[1, 0, 0], [0, -1, 0], [0, 0, -1]]

geomagnetic:
  # The Earth's field where the vehicle is. wmm: the World Magnetic Model 2025 at the position
  # below, or at the MTi-G710's GNSS position once it reports one. fixed: the values below.
  source: wmm
  latitude_deg: 45.75       # geodetic, deg (the paper's site, Harbin)
  longitude_deg: 126.63     # deg east
  height_m: 0.0             # above the WGS84 ellipsoid, m
  decimal_year: 0.0         # date for the model, e.g. 2026.95; 0 = today
  use_device_position: true
  declination_deg: 0.0      # fixed: east positive, deg
  inclination_deg: 60.0     # fixed: positive down, deg
  # The reference intensity in magnetometer units. The Xsens unit is normalised to the field where
  # the device was last calibrated, so 0 (the default) learns it from the data at the first rest.
  intensity_units: 0.0

estimator:
  mode: vehicle             # vehicle: flat road, magnetometer only in motion; free: handheld, 3-D
  heading_decimation: 1     # publish every Nth estimate on <prefix>HEADING

calibration:
  file: /var/lib/magheadd/calibration.yaml  # results of the hard-iron procedure, per device id
  load_at_start: true       # apply this device's calibration from the file at start
  save_on_success: true     # write a successful calibration to the file (atomically)

lcm:
  url: udpm://239.255.76.67:7667?ttl=0      # ttl=0 keeps traffic on this computer; `--lcm-url` overrides
  channel_prefix: MAGHEAD_  # <prefix>IMU, HEADING, CALIBRATION, STATUS, COMMAND; one prefix per IMU
  publish_imu: true         # publish every decoded sample (what lcm-logger records for replay)

realtime:
  priority: 0               # SCHED_FIFO priority for the I/O and estimator threads (1-99), 0 = off
  lock_memory: false        # mlockall(): no page faults on the sample path (needs CAP_IPC_LOCK)

log:
  level: info               # trace | debug | info | warn | error (`--verbose` = debug)
