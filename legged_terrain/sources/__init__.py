"""The interchangeable sources: hardware driver, bag replay, recorder, and the telemetry codec."""
