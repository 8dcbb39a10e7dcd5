"""Numbers of the paper that more than one package builds on (one place for each)."""

#: Eq. (1), highest power first: T = 0.072 V^3 - 0.3033 V^2 + 2.2459 V + 38.1792 (degC, V).
EQ1_COEFFICIENTS = (0.0720, -0.3033, 2.2459, 38.1792)
