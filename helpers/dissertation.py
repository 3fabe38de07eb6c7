"""The numbers printed in the dissertation's tables 4.1 to 4.4, for side-by-side display.

Tables 4.3 and 4.4 were not measured: the author's statistics.ipynb drew them from normal
distributions (see ``original_code_facts.md``, section 5). Tables 4.1 and 4.2 are the summaries
of the author's 100 repeats, as printed.
"""

import pandas as pd

DESCRIBE_INDEX = ["count", "mean", "std", "min", "25%", "50%", "75%", "max"]

# Tables 4.1 (share of won episodes in phase 2) and 4.2 (interactions per won episode):
# {metric: {column as printed: describe() values in DESCRIBE_INDEX order}}
TABLES_4_1_AND_4_2 = {
    "won_fraction": {
        "From scratch": [100, 0.51, 0.09, 0.29, 0.46, 0.51, 0.57, 0.73],
        "Prior Q": [100, 0.54, 0.08, 0.39, 0.48, 0.54, 0.58, 0.74],
    },
    "interactions_per_win": {
        "From scratch": [100, 36.06, 9.13, 26.18, 31.48, 33.66, 36.32, 76.31],
        "Prior Q": [100, 33.07, 4.07, 24.67, 30.59, 32.67, 34.85, 47.88],
    },
}

# Table 4.3: per map, the share of the 10 warm-start runs that solve faster than the standard run
TABLE_4_3 = pd.Series(dict(zip(DESCRIBE_INDEX, [100, 0.25, 0.11, 0.00, 0.17, 0.24, 0.35, 0.49])), name="dissertation")

# Table 4.4: episodes to solve, best warm start against the standard run (maps where one beat it)
TABLE_4_4 = pd.DataFrame(
    {
        "A2C with WS": [97, 215.28, 58.56, 81.00, 176.00, 213.00, 247.00, 367.00],
        "A2C": [97, 385.04, 97.08, 172.00, 311.00, 384.00, 454.00, 612.00],
    },
    index=DESCRIBE_INDEX,
)
