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
  gnss_outputs: true        # also ask for the GNSS position, velocity and UTC (4 Hz): the magnetic model,
                            # learning while driving, time stamps; false for an MTi without GNSS
  silence_timeout_s: 1.0    # no frame for this long: the device is taken as gone and reopened
  reconnect_min_s: 0.25     # first wait before reopening, s; doubles after each failure ...
  reconnect_max_s: 8.0      # ... up to this, s
  setup_timeout_s: 0.5      # wait for each reply during setup, s
  setup_retries: 4          # tries per setup command
  # Every message's utime is the host time at which the sample was taken: the clock model maps
  # the device's clock to the host's from the earliest arrivals (on a serial port less the
  # frame's own transmission time at `baud`), then takes this off: the device's delay from the
  # physical sample to the first byte of its frame, us (0..100000). Xsens documents it per
  # series: the MTi 10/100-series (MTi-G-710) user manual (MT0605P) says "far below 2 ms" and
  # gives no figure; the older MTi/MTx manual (MT0100P) gives 0.31 ms for calibrated data
  # (2.55 ms worst case for orientation). Measure yours (e.g. against a PPS) and set it here.
  output_delay_us: 0
  # host: utime on this host's clock. gnss_utc: on the MTi-G710's UTC while it has a GNSS fix
  # (this host's clock until the first fix). Either way status_t.host_minus_gnss_utc_us says how
  # far this host's clock is from GNSS UTC, when the device reports it.
  utime_source: host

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
  learn_rest_s: 1.0         # s of rest averaged to learn the field when it is not known

estimator:
  mode: vehicle             # vehicle: flat road, magnetometer only in motion; free: handheld, 3-D
  heading_decimation: 1     # publish every Nth estimate on <prefix>HEADING
  # gyro_only_after_s: 3.0  # no magnetometer reading used this long: heading_t.gyro_only, s

# Tuning. The values shown (commented out) are the estimator's defaults, set for the MTi-G710;
# uncomment a key to change it. docs in core/estimation/*.hpp give each one's meaning.

detector:
  # Static/moving: a sensor at rest has a quiet gyro and accelerometer over a short window.
  # window_s: 0.15          # window length, s (window_samples when 0)
  # window_samples: 15      # window length in samples, 2..256, when window_s is 0
  # acc_noise_std: 0.05     # accel noise plus vibration at rest, m/s^2
  # gyr_noise_std: 0.01     # gyro noise plus residual bias, rad/s
  # threshold: 1.0          # on the test statistic (dimensionless); higher calls more samples static
  # gravity: 9.80665        # m/s^2, also used by both filters
  # gravity_tolerance: 0.2  # | |mean f| - g | allowed at rest, m/s^2
  # enter_static_s: 0.25    # quiet time before static is declared, s
  # leave_static_s: 0.0     # loud time before moving is declared, s
  # max_mean_rate: 0.004    # |mean rate| at rest once the gyro bias is known, rad/s
  # max_acc_drift: 0.008    # drift of the mean specific force while static, m/s^2 (0 = off);
                            # raise it for an IMU much noisier than the MTi
  # noise_adapt_max: 1.0    # > 1: learn the accelerometer's own noise at rest and widen
                            # acc_noise_std (up to this factor) and max_acc_drift to it, for an
                            # IMU noisier than the MTi; 1 = off (3 finds the rests of BROAD's IMU)
  # noise_floor_rise_s: 10.0  # how fast that learnt noise may rise, s per factor e in variance

calibration:
  file: /var/lib/magheadd/calibration.yaml  # results of the hard-iron procedure, per device id
  load_at_start: true       # apply this device's calibration from the file at start
  save_on_success: true     # write a successful calibration to the file (atomically)
  save_learnt: true         # vehicle mode: keep the car's iron learnt while driving there too,
                            # so that the next start begins from it
  procedure:
    # Hold each axis up, still, in turn (maghead-calibrate guides it).
    # hold_s: 30.0            # still time per pose, s (the paper: 120)
    # max_interruption_s: 1.0 # a motion this short pauses a hold; longer fails it, s
    # min_poses: 3            # poses needed (3..12)
    # timeout_s: 900.0        # the whole procedure at most, s
    # good_enough_rel: 0.001  # done when the hard-iron std per axis is below this fraction of the field
    # max_hard_iron_rel: 10.0 # a hard iron larger than this many fields is refused
    # max_acc_bias: 0.5       # an accelerometer bias above this is refused, m/s^2
    # max_gyr_bias: 0.1       # a gyro bias above this is refused, rad/s
  hard_iron_filter:
    # The procedure's filter (stage 1).
    # gyr_noise_density: 1.75e-4  # rad/s/sqrt(Hz)
    # acc_rest_std: 0.03      # accel observation at rest, m/s^2
    # gyr_rest_std: 0.003     # zero-rate observation at rest, rad/s
    # mag_noise_rel: 0.004    # magnetometer noise per sample, fraction of the field

heading:
  # The heading filter (stage 2) and its magnetometer gate.
  # gyr_noise_density: 1.75e-4  # rad/s/sqrt(Hz)
  # gyr_bias_walk: 2.0e-5   # rad/s/sqrt(s)
  # gyr_rest_std: 0.003     # zero-rate observation at rest, rad/s
  # acc_rest_std: 0.3       # accel observation at rest, m/s^2
  # mag_noise_rel: 0.02     # magnetometer noise per sample, fraction of the field
  # mag_tilt_noise_rel: 0.05  # free mode: the same in the two directions that see only the tilt
  # level_std_deg: 5.73     # vehicle mode: flat-road pseudo-observation, deg
  # level_interval_s: 10.0  # vehicle mode: taken once per this much motion (a grade lasts)
  # free_acc_interval_s: 0.5  # free mode: the accel in motion, averaged in the navigation frame
                            # over this window into one tilt update, s (0 = every sample) ...
  # free_acc_std: 0.03      # ... whose std is this floor, m/s^2, ...
  # free_acc_correlation_s: 0.015  # ... plus the window's own scatter / min(n, window / this), s
  # free_acc_norm_tolerance: 5.0   # ... of windows whose samples all have | |f| - g | below this, m/s^2 ...
  # free_max_rate: 20.0     # ... and the rate below this, rad/s
  # free_velocity_std: 0.5  # free mode: the accel also integrated into a horizontal velocity,
                            # held to zero with this std at each window's end, m/s (0 = off)
  # mag_interval_s: 0.05    # magnetometer samples, each gated alone, averaged over this long
                            # into one update, s (0 = every sample)
  # rest_interval_s: 0.02   # at rest, the zero-rate and accelerometer observations averaged
                            # over this long into one update each, s (0 = every sample)
  # gate_norm: true         # reject a magnetometer sample whose |m| is off the reference ...
  # gate_norm_rel: 0.06     # ... by more than this fraction of the field
  # gate_dip: true          # reject one whose dip angle is off the reference ...
  # gate_dip_deg: 4.0       # ... by more than this, deg
  # gate_nis: true          # reject one whose innovation fails the chi-square test ...
  # gate_nis_threshold: 16.27  # ... chi2(3) at 0.999
  # nis_lockout_s: 5.0      # after this long of innovation-only rejections, trust the field again
                            # (heading and gyro bias back to their initial uncertainty), s
  # mag_holdoff_s: 3.0      # vehicle mode: after a norm or dip rejection, keep the magnetometer out
                            # until the field has passed both gates this long, s
  # mag_disturbance_inflation: 10.0  # vehicle mode: magnetometer noise grows with the field's
                            # departure from the reference (a fading disturbance weighs less)

vehicle_calibration:
  # The car's iron from circles driven (maghead-calibrate --vehicle, maghead-offline
  # --calibrate-vehicle): each of 8 heading sectors of 45 deg needs samples_per_sector, half from
  # left turns and half from right; a fit outside these bounds fails by name.
  # samples_per_sector: 90     # one sample per degree turned: 90 is a full circle each way
  # timeout_s: 600             # s without full coverage: too little coverage
  # max_tilt_deg: 12           # apparent tilt above which a sample is left out, deg
  # max_tilted_fraction: 0.3   # more samples tilted than this: too much tilt
  # outlier_rel: 0.05          # a sample this far off the ellipse (fraction of the field) is an outlier
  # max_outlier_fraction: 0.1  # more outliers than this: a disturbance in the data
  # max_residual_rel: 0.02     # residual RMS above this fraction of the field: out of bounds
  # max_offset_rel: 2.0        # offset above this fraction of the field: out of bounds
  # max_axis_ratio: 1.5        # an ellipse flatter than this: out of bounds

vehicle_learning:
  # Vehicle mode: the car's iron refined while driving, and with the device's GNSS velocity the
  # course on straight road as a heading observation; the mounting's yaw misalignment (GNSS
  # course minus the IMU's heading) is estimated and reported in status_t.
  # enabled: true                      # learn while driving
  # apply_misalignment: false          # turn the published heading by the misalignment (the vehicle's heading)
  # calibrate_from_turns: true         # fit the car's iron to the drive's turns, as the in-vehicle
  #                                     # calibration does, while no vehicle correction is in use
  # min_speed_mps: 4.0                 # slower: the course is not used, m/s
  # max_yaw_rate_deg_s: 1.7            # faster turning: not straight road, deg/s
  # straight_s: 3.0                    # straight this long before the course is used, s
  # gnss_velocity_std: 0.1             # the receiver's velocity noise per axis, m/s
  # course_std_floor_deg: 1.0          # the course's std at least (lane changes, lever arm), deg
  # initial_misalignment_std_deg: 10.0 # what is assumed of the mounting's yaw before learning, deg
  #                                     # (also the std a heading led by the GNSS course carries)

online_hard_iron:
  # The hard iron estimated while the sensor turns (a magnet fixed to the board, found without a
  # procedure); it replaces the stored calibration when it differs from it by more than apply_rel.
  # use: free_mode_only     # off | free_mode_only | always
  # apply_rel: 0.1          # fraction of the field
  # refine_rel: 0.01        # an applied estimate is refreshed when it moves by this fraction
  filter:
    # update_interval_s: 0.02  # its magnetometer update at most this often, s (0 = every sample)

lcm:
  url: udpm://239.255.76.67:7667?ttl=0      # ttl=0 keeps traffic on this computer; `--lcm-url` overrides
  channel_prefix: MAGHEAD_  # <prefix>IMU, HEADING, CALIBRATION, STATUS, COMMAND; one prefix per IMU
  publish_imu: true         # publish every decoded sample (what lcm-logger records for replay)
  # publish_raw: false      # publish the device's bytes as read on <prefix>RAW (what maghead-log
                            # records for maghead-replay); command_t.CMD_PUBLISH_RAW switches it
  commands_from: this_host  # this_host: the kernel drops COMMAND datagrams sent from other hosts |
                            # any: from every host (needs command_key_file)
  # command_key_file: /etc/magheadd/command.key  # every command must be signed with this key:
                            # hex, not readable by others, e.g. (umask 077; head -c 32 /dev/urandom |
                            # od -An -tx1 | tr -d ' \n' > FILE); maghead-calibrate --key-file signs.
                            # Default "": commands are not signed
  # command_max_age_s: 30   # a signed command's utime at most this far from our clock, s

realtime:
  priority: 0               # SCHED_FIFO priority for the I/O and estimator threads (1-99), 0 = off
  lock_memory: false        # mlockall(): no page faults on the sample path (needs CAP_IPC_LOCK)

log:
  level: info               # trace | debug | info | warn | error (`--verbose` = debug)
