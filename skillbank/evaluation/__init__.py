"""The reports' computations: recognition and segmentation on the simulated splits, a
foreign library, and the headline figures with their intervals."""
