"""Write mshts_5500x6500_liner_heights_SYNTHETIC.csv: SYNTHETIC lifter-height readings of the MSHTS
5500 x 6500 mill's wave liner, constructed from one statement of seed 003 (Sec. 3.2): the linings are
changed at full wear of the 76 mm wave lifters after one year on average (l = 0.076 m/year).

Construction: one year = 8760 h calendar at the shipped scenario's availability 156 / 168 (a 12 h stop a
week) = 8134 operating hours; the mean wave height falls linearly from 76 mm to 0 over them; readings every
1000 operating hours up to 7000 h, with a gauge error of 2 mm (1-sigma, normal, seed 3), not below 0.
These are not plant measurements; they stand in for them until real readings are imported.
"""
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
H0_M = 0.076                        # seed 003 Sec. 3.2: wave height l = 76 mm
LIFE_OP_H = 8760.0 * 156.0 / 168.0  # one year of calendar time at the scenario's availability
SIGMA_M = 0.002                     # assumed gauge error (ultrasonic / template reading), 1-sigma


def main():
    rng = np.random.default_rng(3)
    h = np.arange(0.0, 7001.0, 1000.0)
    v = np.maximum(0.0, H0_M * (1.0 - h / LIFE_OP_H) + rng.normal(0.0, SIGMA_M, h.size))
    v[0] = H0_M                    # the new liner is measured exactly (drawing dimension)
    lines = ["# SYNTHETIC lifter heights of the MSHTS 5500 x 6500 wave liner (not plant data): seed 003 Sec. 3.2",
             "# one-year life of the 76 mm waves, linear loss over 8134 operating hours, 2 mm gauge noise (seed 3);",
             "# written by make_mshts_liner_measurements.py",
             "operating_h,lifter_height_m"]
    lines += [f"{a:.0f},{b:.5f}" for a, b in zip(h, v)]
    (HERE / "mshts_5500x6500_liner_heights_SYNTHETIC.csv").write_text("\n".join(lines) + "\n")


if __name__ == "__main__":
    main()
