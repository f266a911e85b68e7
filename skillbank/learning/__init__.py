"""Learning skills from demonstrations: preprocessing, the library, augmentation,
Detach-ROCKET (``rocket/``), novelty, recognition, calibration and the model store."""
