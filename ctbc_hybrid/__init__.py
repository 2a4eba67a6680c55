"""ctbc-hybrid: contact-triggered blind climbing for wheeled bipedal robots."""

__version__ = "0.1.0"
