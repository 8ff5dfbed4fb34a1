"""Navigation estimators. Pure: samples in, estimates out, time only from the samples."""
