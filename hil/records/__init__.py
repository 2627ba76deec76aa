"""What a run leaves.

TDMS recordings and the collection policy, reports, the paper's Table 8 and figures, offline
diagnosis and prognosis, JSON output.
"""
