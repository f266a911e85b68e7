"""Detach-ROCKET: random convolutional kernel features (sktime's ROCKET family), Sequential
Feature Detachment, and a ridge classifier; one concept per module, as in ruptures."""
