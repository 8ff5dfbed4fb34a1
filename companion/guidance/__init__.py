"""Guidance laws. Pure: estimates and targets in, setpoints out, time only from the estimates."""
