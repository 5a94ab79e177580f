"""Fitting the twin to data: ``dualpam calibrate`` (pure: no rclpy at import).

The fitted parameters and their bounds (`parameters`), target metric tables (`targets`),
recorded runs replayed into the twin (`bag_runs`), the residuals of a parameter vector
(`problems`), the outer gain's limit as residuals (`gain_limit`), parallel evaluation on local
cores or a Ray cluster (`evaluators`), the fit itself (`fit`: CMA-ES for the non-smooth
parameters, bounded least squares for the smooth ones), its outputs (`outputs`), the command
(`command`) and its benchmark (`bench`).
"""
