# Parameters of the PT326 graph: the paper's bench (sensor position 1) and controller (eq. 3).
# Load with:  ros2 run <pkg> <node> --ros-args --params-file params/pt326.yaml
# Every node reads its own section; numbers must be floats where the node expects floats.
# Keys are /**/<node>: they apply at the root and in any namespace (-r __ns:=/bench2).
# Generated reference of every parameter: docs/parameters.md.

# Values two nodes share are set once, in the /** section at the end (sample_time,
# output_limits), or checked equal by the tools that start a graph (the calibration: driver
# and calibration), which refuse a file where they differ.

/**/driver:
  ros__parameters:
    backend: simulated          # or usb1208fs (the real DAQ)
    command_timeout_samples: 3  # heater to 0 V when no command arrived for this many samples
    trip_temperature: 75.0      # degC: over-temperature trip (latched; call ~/reset_trip)
    trip_reset_margin: 5.0      # degC below the limit before ~/reset_trip is accepted
    calibration_coefficients: [0.0720, -0.3033, 2.2459, 38.1792]  # must equal calibration's
    sim:
      sensor_position: 1
      throttle_deg: 40.0
      ambient_temperature: 29.6
      noise: true
      seed: 0
    # the real bench (backend: usb1208fs; every usb1208fs.* parameter: docs/hardware.md)
    # usb1208fs:
    #   serial_number: "01AB1234"   # quoted; list_daq shows it; empty: the only box attached
    #   output_volts_scale: 1.0     # DAQ volts per commanded volt (the paper's x3.25 amplifier)

/**/calibration:
  ros__parameters:
    coefficients: [0.0720, -0.3033, 2.2459, 38.1792]  # eq. (1), highest power first; = driver's
    signal_range: [-3.0, 8.0]                          # measured signal, V

/**/switching_pi:
  ros__parameters:
    kp: [1.3, 1.5, 1.8]        # eq. (3), regions I, II, III (V/degC)
    ki: [0.11, 0.13, 0.12]     # eq. (3) (V/(degC s))
    region_bounds: [1.0, 2.0]  # previous actuator value, V
    hysteresis: 0.05           # V around each bound
    form: predictive           # the three PI laws on the Smith-predicted temperature, with a
                               # predictive brake (docs/controller.md); or positional (the PI
                               # on the measurement, derivative), velocity (eq. 3 as published)
    # steady-state feedforward: the input that holds each temperature. Default: the paper's
    # staircase (section III: 0, 1, 2, 3 V -> 29.6, 39.5, 48.7, 59.0 degC); `tune` writes it
    # from your own bench's identification.
    use_feedforward: true
    feedforward_temperatures: [29.6, 39.5, 48.7, 59.0]
    feedforward_inputs: [0.0, 1.0, 2.0, 3.0]
    derivative_time: 0.2       # s: derivative on the measurement (form positional only)
    derivative_filter: 0.3     # s: its first-order filter
    # form predictive: the plant model of its predictor and brake (the paper's identification)
    model_time_constants: [5.0, 6.5, 15.0, 16.0]  # s, heater, at the feedforward inputs (eq. 2)
    heater_input_max: 4.0      # V: the trainer's input saturates at 13 V (x3.25 interface)
    sensor_lag: 0.3            # s, the thermistor's air-path lag
    transport_delay: 0.15      # s, heater to sensor the predictor compensates: the middle of the holes' 0.09-0.22 s
    measurement_filter: 0.1    # s, first-order filter of the measurement (predicted: no lag)
    bumpless_decay: 0.5        # s, the region-switch transfer term decays with this
    learn_gain: true           # learn the plant's gain at every sample; model and feedforward use it
    gain_limits: [0.5, 2.0]
    learn_time: 3.0            # s: the gain's least squares forget older samples with this
    learn_fall_time: true      # learn tau(0) during each 0 V fall (the fall ends at the known ambient)
    fall_scale_limits: [0.5, 1.5]  # x model_time_constants[0]
    brake_threshold: 1.0       # degC: larger steps at the limit until the predictive brake
    brake_lookahead: 0.1       # s: the brake looks one command ahead
    setpoint_limits: [25.0, 70.0]  # degC; others are refused and the previous one kept
    temperature_timeout: 1.0       # s without a temperature sample: stop integrating, WARN

/**/setpoint_profile:
  ros__parameters:
    setpoints: [35.0, 45.0, 55.0, 45.0, 35.0]
    durations: [100.0]

# Values the driver and the controller must share, set once for every node of the bench.
# Keep this section LAST: rcl applies a file's sections in the order their keys first appear,
# and a command line's -p name:=value joins the /** section, so with /** first a
# `--params-file pt326.yaml -p backend:=usb1208fs` would lose to /**/driver's backend.
/**:
  ros__parameters:
    sample_time: 0.1            # s, the paper's
    output_limits: [0.0, 4.095] # DAQ analog output, V: what the driver writes at most and
                                # the controller's actuator limits
