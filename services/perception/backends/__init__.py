"""Detector backends; each module registers its class in ``services.perception.detector.DETECTORS``."""
