"""aecom_gym: Gymnasium environments for AeCoM, an aerial continuum manipulator."""

__version__ = "0.1.0"
