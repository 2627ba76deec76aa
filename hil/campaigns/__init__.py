"""Many runs at once: the diagnosis, prognosis and calibration campaigns.

The diagnosis campaigns (Tables 5 and 7), the prognosis campaign and the calibration against the
paper's Section VIII.
"""
