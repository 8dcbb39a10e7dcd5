"""The PT326 bench's facts: the paper's numbers and the DAQ's ranges, one place for each.

Every package builds on these; none writes them again. Paper: Hussain, Riaz, Rehan and Ahmed,
*Regional System Identification and Computer Based Switchable Control of a Nonlinear Hot Air
Blower System* (``shared/paper``).
"""

#: Eq. (1), highest power first: T = 0.072 V^3 - 0.3033 V^2 + 2.2459 V + 38.1792 (degC, V).
EQ1_COEFFICIENTS = (0.0720, -0.3033, 2.2459, 38.1792)
#: The interface circuit's output span, the measured signal (V; section II).
MEASURED_SIGNAL_RANGE = (-3.0, 8.0)

#: USB-1208FS analog output: 0..4095 counts of 1 mV.
DAQ_OUTPUT_COUNTS = 4095
DAQ_OUTPUT_VOLTS_PER_COUNT = 0.001
DAQ_OUTPUT_RANGE = (0.0, DAQ_OUTPUT_COUNTS * DAQ_OUTPUT_VOLTS_PER_COUNT)  # V: 0..4.095
#: USB-1208FS analog input, differential +-10 V, signed 12 bit.
ADC_FULL_SCALE_V = 10.0
ADC_MAX_COUNT = 2047

#: The paper's sample time (s) and the bilinear (Tustin) discretisation at it.
SAMPLE_TIME = 0.1
#: Input regions I, II, III by the previous actuator value: u < 1 V, 1 <= u < 2 V, u >= 2 V.
REGION_BOUNDS = (1.0, 2.0)
#: Eq. (3): Kp and Ki of regions I, II, III.
EQ3_KP = (1.3, 1.5, 1.8)
EQ3_KI = (0.11, 0.13, 0.12)
#: Eq. (2): (K degC/V, tau s) of regions I, II, III.
EQ2_MODELS = ((9.5, 6.5), (8.0, 15.0), (10.0, 16.0))
#: Section III's staircase: the inputs held (V) and where each 60 s step ended (degC).
STAIRCASE_INPUTS = (0.0, 1.0, 2.0, 3.0)
STAIRCASE_STEP_TIME = 60.0  # s
STAIRCASE_TEMPERATURES = (29.6, 39.5, 48.7, 59.0)
AMBIENT_TEMPERATURE = STAIRCASE_TEMPERATURES[0]

#: The trainer's inlet throttle scale (deg; trainer facts: 20-90 deg).
THROTTLE_RANGE_DEG = (20.0, 90.0)

#: Where the driver's over-temperature trip may be set (degC): above the ambient of any lab,
#: and below what the trainer reaches at full heat (trainer facts: ambient to about 60-70 degC).
TRIP_TEMPERATURE_RANGE = (20.0, 80.0)
