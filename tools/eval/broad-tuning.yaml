# A magheadd configuration for the BROAD IMU (286 Hz, noisier than the MTi-G710), for
# `MAGHEAD_EVAL_OURS_ARGS="--config tools/eval/broad-tuning.yaml" make eval`. The defaults are set
# for the MTi at 100 Hz, and with them the rest detector never calls this IMU static; these keys
# make it do so. One file for all five recordings, chosen on them: read its figures as what the
# filter can do once tuned to an IMU, not as a held-out result.
detector:
  acc_noise_std: 0.085    # the defaults (0.05, 0.01) scaled by sqrt(286 / 100)
  gyr_noise_std: 0.017
  max_acc_drift: 0.04     # this IMU's window-mean noise is above the default 0.008
  threshold: 0.5
heading:
  gyr_rest_std: 1.0       # no zero-rate update at rest: it pins the gyro bias, and BROAD 30 (a
                          # magnet in the room) then drifts in motion
  acc_rest_std: 0.2       # a stronger accelerometer update at rest
