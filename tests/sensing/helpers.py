"""Shared helpers of the sonar tests."""

from __future__ import annotations

import math

from mecanav.sensing.sonar import SonarConfig

FOV = math.radians(15.0)
HALF = FOV / 2
EXACT = SonarConfig(noise_std_m=0.0, noise_range_frac=0.0, quantization_m=0.0)
